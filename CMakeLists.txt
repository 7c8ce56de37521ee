cmake_minimum_required(VERSION 3.22)
project(carf VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------------------
# Options
option(CARF_BUILD_TESTS "Build the GoogleTest suite" ON)
set(CARF_WITH_CUDA "AUTO" CACHE STRING
    "Build the CUDA backend: AUTO (when nvcc is found), ON, OFF, or EMULATE (its sources as C++ on the CPU, for tests)")
set_property(CACHE CARF_WITH_CUDA PROPERTY STRINGS AUTO ON OFF EMULATE)

# Sanitizers for the whole build, e.g. -DCARF_SANITIZE=address,undefined
# (scripts/sanitize.sh builds such a tree in build-sanitize/ and runs the unit tests).
set(CARF_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list (empty: none)")
if(CARF_SANITIZE)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=${CARF_SANITIZE}> $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-sanitize-recover=undefined>)
  add_link_options(-fsanitize=${CARF_SANITIZE})
endif()

# libFuzzer targets of the parsers (tests/fuzz; scripts/fuzz.sh configures
# such a build with clang in build-fuzz/, together with the sanitizers above).
option(CARF_FUZZ "Build the libFuzzer targets fuzz_<parser> (clang only)" OFF)
if(CARF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CARF_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=fuzzer-no-link>)
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# ---------------------------------------------------------------------------
# Instruction set. The referring field's dense algebra (Eigen GEMMs) runs
# about twice as fast with AVX2 + FMA, and Eigen selects its kernels at compile
# time, so the whole build targets x86-64-v3 when the build machine has it
# (AUTO). Build with -DCARF_ARCH=baseline for an older CPU; the rasterizer
# still picks its AVX2 kernels at run time there.
set(CARF_ARCH "AUTO" CACHE STRING "x86-64 instruction set: AUTO, v3 (AVX2 + FMA) or baseline")
set_property(CACHE CARF_ARCH PROPERTY STRINGS AUTO v3 baseline)
set(CARF_ARCH_V3 OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  if(CARF_ARCH STREQUAL "v3")
    set(CARF_ARCH_V3 ON)
  elseif(CARF_ARCH STREQUAL "AUTO")
    include(CheckCXXSourceRuns)
    check_cxx_source_runs("int main() { return __builtin_cpu_supports(\"avx2\") && __builtin_cpu_supports(\"fma\") ? 0 : 1; }"
                          CARF_HOST_HAS_AVX2_FMA)
    set(CARF_ARCH_V3 ${CARF_HOST_HAS_AVX2_FMA})
  endif()
endif()
if(CARF_ARCH_V3)
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=x86-64-v3>)
endif()
message(STATUS "CaRF instruction set: ${CARF_ARCH} (x86-64-v3: ${CARF_ARCH_V3})")

# ---------------------------------------------------------------------------
# CUDA (optional): compiled whenever nvcc is present, used at run time only
# when a device exists.
set(CARF_CUDA_ENABLED OFF)
set(CARF_CUDA_EMULATION OFF)
if(CARF_WITH_CUDA STREQUAL "EMULATE")
  # The CUDA sources compiled as C++ against tests/cuda_emulation (a CPU
  # stand-in for the runtime, CUB and the kernel launch): their kernels run,
  # one block at a time, and the GPU tests compare them with the CPU backend
  # on machines without a GPU (scripts/cuda_emulation.sh).
  set(CARF_CUDA_ENABLED ON)
  set(CARF_CUDA_EMULATION ON)
  set(CARF_CUDART carf_cuda_emulation)
  add_library(carf_cuda_emulation INTERFACE)
  target_include_directories(carf_cuda_emulation INTERFACE ${CMAKE_SOURCE_DIR}/tests/cuda_emulation/include)
  target_compile_definitions(carf_cuda_emulation INTERFACE CARF_CUDA_EMULATION=1)
elseif(NOT CARF_WITH_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  if(NOT DEFINED CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
    set(CMAKE_CUDA_COMPILER /usr/local/cuda/bin/nvcc)
  endif()
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 80 90)
    endif()
    enable_language(CUDA)
    set(CMAKE_CUDA_STANDARD 17)
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    find_package(CUDAToolkit REQUIRED)
    set(CARF_CUDA_ENABLED ON)
    # The CUDA runtime every CUDA-using target links: shared by default; static
    # for binaries carried to another machine (scripts/gpu_bundle.sh).
    option(CARF_CUDA_STATIC_RUNTIME "Link the CUDA runtime statically" OFF)
    if(CARF_CUDA_STATIC_RUNTIME)
      set(CARF_CUDART CUDA::cudart_static)
    else()
      set(CARF_CUDART CUDA::cudart)
    endif()
  elseif(CARF_WITH_CUDA STREQUAL "ON")
    message(FATAL_ERROR "CARF_WITH_CUDA=ON but no CUDA compiler was found")
  endif()
endif()
message(STATUS "CaRF CUDA backend: ${CARF_CUDA_ENABLED} (emulated on the CPU: ${CARF_CUDA_EMULATION})")

# ---------------------------------------------------------------------------
# Dependencies (Debian 12 packages, installed by scripts/setup.sh)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc calib3d)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)

include(cmake/CarfHelpers.cmake)

# Developer aid: folder names under libs/, apps/ and tests/ to leave out of the
# build (e.g. -DCARF_EXCLUDE="text;carf_embed" while a library is half-written).
set(CARF_EXCLUDE "" CACHE STRING "Folders of libs/, apps/, tests/ to skip")

# ---------------------------------------------------------------------------
# Libraries, apps, pipelines. Each folder with a CMakeLists.txt is picked up so
# that adding a library never needs an edit here; libraries come first because
# apps and tests link them.
set(CARF_LIB_ORDER core colmap)
foreach(lib ${CARF_LIB_ORDER})
  add_subdirectory(libs/${lib})
endforeach()
file(GLOB carf_lib_dirs RELATIVE ${CMAKE_SOURCE_DIR}/libs ${CMAKE_SOURCE_DIR}/libs/*)
list(SORT carf_lib_dirs)
foreach(lib ${carf_lib_dirs})
  if(NOT lib IN_LIST CARF_LIB_ORDER AND NOT lib IN_LIST CARF_EXCLUDE AND EXISTS ${CMAKE_SOURCE_DIR}/libs/${lib}/CMakeLists.txt)
    add_subdirectory(libs/${lib})
  endif()
endforeach()
if(EXISTS ${CMAKE_SOURCE_DIR}/pipelines/CMakeLists.txt)
  add_subdirectory(pipelines)
endif()
add_subdirectory(apps)

if(CARF_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
