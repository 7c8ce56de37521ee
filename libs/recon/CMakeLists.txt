# FLANN is used header-only (its k-d tree templates); its serialisation code
# references LZ4, so that library is linked.
find_path(CARF_FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(CARF_LZ4_LIBRARY lz4 REQUIRED)

carf_add_library(NAME recon
  SOURCES src/adam.cc src/image_loss.cc src/training_views.cc src/init_gaussians.cc src/densify.cc
          src/pretrain_options.cc src/trainer.cc src/checkpoint_io.cc src/pretrain_stage.cc
  # Pretraining on the GPU (docs/recon.md), compiled whenever nvcc is found.
  CUDA_SOURCES src/cuda/device_trainer.cc src/cuda/device_adam.cc src/cuda/device_loss.cu src/cuda/device_optim.cu
  DEPS carf::core carf::colmap carf::splat Eigen3::Eigen ${OpenCV_LIBS} ${CARF_LZ4_LIBRARY})
target_include_directories(carf_recon SYSTEM PRIVATE ${CARF_FLANN_INCLUDE_DIR})

# Adam's element loop vectorises its square roots only without errno.
set_source_files_properties(src/adam.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")

if(CARF_CUDA_ENABLED)
  # Pretraining throughput on the GPU (scripts/gpu_check.sh runs it).
  carf_add_app(NAME carf_bench_train_cuda SOURCES bench/bench_train_cuda.cc
               DEPS carf::recon CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_include_directories(carf_bench_train_cuda PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/bench)
endif()
