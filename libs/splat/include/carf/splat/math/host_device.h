// CARF_HOST_DEVICE marks the shared math (projection, covariance, SH,
// compositing) so that one definition serves the CPU backend and the CUDA
// kernels. It expands to nothing in host-only compilation units, so these
// headers never drag CUDA into a CPU-only build.
#pragma once

#if defined(__CUDACC__)
#define CARF_HOST_DEVICE __host__ __device__
#else
#define CARF_HOST_DEVICE
#endif

// Always inlined, also in unoptimised builds: for templates that the CPU tile
// kernels instantiate with vector types in both their baseline and their AVX2
// unit. With GCC the shared headers keep the baseline target in the AVX2 unit
// (tiles_avx2.cc), so inlining is what compiles them into its AVX2 callers (an
// out-of-line baseline copy would also pass 256-bit vectors by another ABI);
// with other compilers, which build that whole unit for AVX2, it keeps an
// out-of-line AVX2 copy from being shared with the baseline code.
#if defined(__CUDACC__)
#define CARF_FORCE_INLINE __forceinline__
#elif defined(__GNUC__)
#define CARF_FORCE_INLINE inline __attribute__((always_inline))
#else
#define CARF_FORCE_INLINE inline
#endif
