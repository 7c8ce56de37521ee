# The field itself: model, objective, training step and renders, on the CPU
# and (compiled whenever nvcc is found) on the GPU (docs/refer.md, docs/cuda.md).
carf_add_library(NAME refer_model
  SOURCES src/tensor.cc src/field_config.cc src/field_params.cc src/layers.cc src/field_model.cc
          src/interaction.cc src/attention_keys.cc src/objective.cc src/camera_descriptor.cc src/train_options.cc
          src/trainer.cc src/view_renderer.cc src/lift.cc src/lift_fit.cc src/lift_guard.cc
  CUDA_SOURCES src/cuda/device_objective.cc src/cuda/device_view_renderer.cc src/cuda/device_trainer.cc src/cuda/blas.cc
               src/cuda/gaussian_kernels.cu src/cuda/attention_kernels.cu src/cuda/loss_kernels.cu
  DEPS carf::core carf::splat carf::recon Eigen3::Eigen nlohmann_json::nlohmann_json)
if(CARF_CUDA_ENABLED)
  target_link_libraries(carf_refer_model PUBLIC ${CARF_CUDART})
  if(NOT CARF_CUDA_EMULATION)
    target_link_libraries(carf_refer_model PUBLIC CUDA::cublas)
  endif()
endif()

# The stages around it: workspace inputs, the field's files, training and queries.
carf_add_library(NAME refer
  SOURCES src/field_io.cc src/training_data.cc src/train_stage.cc src/field_predictor.cc src/query_images.cc
          src/query_views.cc src/query.cc src/lift_stage.cc
  DEPS carf::refer_model carf::core carf::colmap carf::splat carf::recon carf::masks carf::pairs carf::text
       Eigen3::Eigen nlohmann_json::nlohmann_json ${OpenCV_LIBS})

if(CARF_CUDA_ENABLED)
  # The field's training throughput on the GPU (scripts/gpu_check.sh runs it).
  carf_add_app(NAME carf_bench_field_cuda SOURCES bench/bench_field_cuda.cc
               DEPS carf::refer_model CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_include_directories(carf_bench_field_cuda PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/bench)
endif()
