# FLANN is used header-only (its k-d tree templates); its serialisation code
# references LZ4, so that library is linked.
find_path(CARF_FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(CARF_LZ4_LIBRARY lz4 REQUIRED)

# RGB 3DGS pretraining (docs/gs_train.md): the carf_pretrain stage.
carf_add_library(NAME gs_train
  SOURCES src/image_loss.cc src/init_gaussians.cc src/densify.cc
          src/pretrain_options.cc src/trainer.cc src/checkpoint_io.cc src/pretrain_stage.cc
  # Pretraining on the GPU (docs/gs_train.md), compiled whenever nvcc is found.
  CUDA_SOURCES src/cuda/device_trainer.cc src/cuda/device_loss.cu src/cuda/device_optim.cu
  DEPS carf::core carf::colmap carf::splat carf::fitting Eigen3::Eigen ${OpenCV_LIBS} ${CARF_LZ4_LIBRARY})
target_include_directories(carf_gs_train SYSTEM PRIVATE ${CARF_FLANN_INCLUDE_DIR})

if(CARF_CUDA_ENABLED)
  # Pretraining throughput on the GPU (scripts/gpu_check.sh runs it).
  carf_add_app(NAME carf_bench_train_cuda SOURCES bench/bench_train_cuda.cc
               DEPS carf::gs_train CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_include_directories(carf_bench_train_cuda PRIVATE ${CMAKE_SOURCE_DIR}/libs/splat/bench)
endif()
