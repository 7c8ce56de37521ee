# The field itself (src/model/): model, objective, training step and renders, on the CPU
# and (compiled whenever nvcc is found) on the GPU (docs/refer.md, docs/cuda.md).
carf_add_library(NAME refer_model
  SOURCES src/model/tensor.cc src/model/field_config.cc src/model/field_params.cc src/model/layers.cc
          src/model/field_model.cc src/model/interaction.cc src/model/attention_keys.cc src/model/objective.cc src/model/field_step.cc
          src/model/camera_descriptor.cc src/model/train_options.cc src/model/trainer.cc src/model/view_renderer.cc
          src/model/lift.cc src/model/lift_fit.cc src/model/lift_guard.cc
  CUDA_SOURCES src/model/cuda/device_objective.cc src/model/cuda/device_view_renderer.cc src/model/cuda/device_trainer.cc
               src/model/cuda/blas.cc src/model/cuda/gaussian_kernels.cu src/model/cuda/attention_kernels.cu
               src/model/cuda/loss_kernels.cu
  DEPS carf::core carf::splat carf::fitting Eigen3::Eigen nlohmann_json::nlohmann_json)
if(CARF_CUDA_ENABLED)
  target_link_libraries(carf_refer_model PUBLIC ${CARF_CUDART})
  if(NOT CARF_CUDA_EMULATION)
    target_link_libraries(carf_refer_model PUBLIC CUDA::cublas)
  endif()
endif()

# The stages around it (src/stage/): workspace inputs, the field's files, training and queries.
carf_add_library(NAME refer
  SOURCES src/stage/field_io.cc src/stage/training_data.cc src/stage/train_stage.cc src/stage/field_predictor.cc
          src/stage/query_images.cc src/stage/query_views.cc src/stage/query.cc src/stage/lift_stage.cc
          src/stage/object_traits.cc
  DEPS carf::refer_model carf::core carf::colmap carf::splat carf::fitting carf::masks carf::pairs carf::text
       Eigen3::Eigen nlohmann_json::nlohmann_json ${OpenCV_LIBS})

if(CARF_CUDA_ENABLED)
  # The field's training throughput on the GPU (scripts/gpu_check.sh runs it).
  carf_add_app(NAME carf_bench_field_cuda SOURCES bench/bench_field_cuda.cc
               DEPS carf::refer_model CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_include_directories(carf_bench_field_cuda PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/bench)
endif()
