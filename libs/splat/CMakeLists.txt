carf_add_library(NAME splat
  SOURCES src/gaussians.cc src/ply_io.cc src/raster_camera.cc src/rasterizer.cc
          src/cpu/preprocess.cc src/cpu/binning.cc src/cpu/tiles.cc
          src/cpu/preprocess_backward.cc src/weight_cache.cc
          src/cuda/device_weights.cc  # host dispatch, in every build (no CUDA: one clear error)
  # The CUDA backend (docs/splat.md), compiled whenever nvcc is found.
  CUDA_SOURCES src/cuda/preprocess.cu src/cuda/binning.cu src/cuda/forward.cu
               src/cuda/backward.cu src/cuda/preprocess_backward.cu src/cuda/rasterizer_cuda.cu
               src/cuda/weights.cu
  DEPS carf::core carf::colmap Eigen3::Eigen)
if(CARF_CUDA_ENABLED)
  # The shared math headers call std:: functions and constexpr helpers from
  # host-device code.
  target_compile_options(carf_splat PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr>)
  target_link_libraries(carf_splat PUBLIC ${CARF_CUDART})
endif()

# Benchmark of the rasterizer (scripts/bench_raster.sh runs it).
carf_add_app(NAME carf_bench_raster SOURCES bench/bench_raster.cc DEPS carf::splat CLI11::CLI11 nlohmann_json::nlohmann_json)
# The naive reference rasterizer of the tests is the yardstick.
target_include_directories(carf_bench_raster PRIVATE ${CMAKE_SOURCE_DIR}/tests/splat)
if(CARF_CUDA_ENABLED)
  # The CUDA rasterizer's benchmark (scripts/bench_raster_cuda.sh, run by scripts/gpu_check.sh).
  carf_add_app(NAME carf_bench_raster_cuda SOURCES bench/bench_raster_cuda.cc
               DEPS carf::splat CLI11::CLI11 nlohmann_json::nlohmann_json ${CARF_CUDART})
  # CPU / CUDA parity on a workspace's pretrained Gaussians (gpu_check.sh, with the sample carried).
  carf_add_app(NAME carf_sample_parity_cuda SOURCES bench/sample_parity_cuda.cc
               DEPS carf::splat CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()

# The tile loops are written branch-free; GCC if-converts (and so vectorises)
# their float selects only when it may assume that comparisons do not trap.
# Results are unchanged: the toolkit never enables floating-point traps.
# On x86-64 the same kernels are also compiled for AVX2 and chosen at run
# time (AVX2 + FMA); -ffp-contract=off lets the compiler fuse nothing but the
# kernels' explicit fused multiply-adds (simd8.h), so the two builds agree to
# float rounding.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_sources(carf_splat PRIVATE src/cpu/tiles_avx2.cc)
  target_compile_definitions(carf_splat PRIVATE CARF_SPLAT_HAVE_AVX2=1)
  # GCC: the file selects AVX2 for the kernels alone by a target pragma (see
  # the file); other compilers compile the whole file for AVX2.
  set(carf_avx2_options "-fno-trapping-math;-fno-math-errno;-Wno-psabi;-ffp-contract=off")
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    list(APPEND carf_avx2_options "-mavx2")
  endif()
  set_source_files_properties(src/cpu/tiles_avx2.cc PROPERTIES COMPILE_OPTIONS "${carf_avx2_options}")
endif()
set_source_files_properties(src/cpu/tiles.cc PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno;-Wno-psabi;-ffp-contract=off")
