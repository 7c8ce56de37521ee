# What the two fitting stages share (docs/fitting.md): the training views of a
# workspace, Adam on the CPU and on the GPU, seeded random streams. Below
# libs/gs_train (3DGS pretraining) and libs/refer (the referring field).
carf_add_library(NAME fitting
  SOURCES src/adam.cc src/training_views.cc
  CUDA_SOURCES src/cuda/device_adam.cu
  DEPS carf::core carf::colmap carf::splat Eigen3::Eigen ${OpenCV_LIBS})

# Adam's element loop vectorises its square roots only without errno.
set_source_files_properties(src/adam.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
