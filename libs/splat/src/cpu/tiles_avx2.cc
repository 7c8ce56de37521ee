// The tile kernels compiled for AVX2 + FMA (the baseline build's operations
// but for the explicit fused multiply-adds of simd8.h's Fma8, so the two agree
// to float rounding; -ffp-contract=off for both, so that the compiler fuses
// nothing else); tiles.cc picks them at run time when the CPU has AVX2 and FMA.
//
// With GCC only the kernels themselves are compiled for AVX2, by a target
// pragma placed after every header they use: the inline functions of the
// standard library and of the shared headers (std::abs, std::max, std::fill,
// std::vector's accessors, std::function, ...) keep the baseline target
// here. Where such a function is not inlined (unoptimised builds) both units
// emit a copy and the linker keeps one for the whole program; compiled for
// AVX2 (as with -mavx2 on the whole file), that copy could run on a CPU
// without AVX2 and fault. Other compilers get -mavx2 for the file (CMake).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <type_traits>
#include <utility>
#include <vector>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/compositing.h"
#include "cpu/cpu_rasterizer.h"

#if defined(__GNUC__) && !defined(__clang__) && !defined(__AVX2__)
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#define CARF_TILES_AVX2_PRAGMA 1
#endif

#define CARF_TILE_NAMESPACE avx2
#define CARF_TILE_AVX2 1  // simd8.h: the AVX forms (GCC 12 does not define __AVX__ under the pragma)
#include "cpu/tile_kernels.h"
#include "cpu/tile_dispatch.h"

#if defined(CARF_TILES_AVX2_PRAGMA)
#pragma GCC pop_options
#endif
