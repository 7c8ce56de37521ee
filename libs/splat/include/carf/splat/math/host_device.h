// CARF_HOST_DEVICE marks the shared math (projection, covariance, SH,
// compositing) so that one definition serves the CPU backend and, later, the
// CUDA kernels. It expands to nothing in host-only compilation units, so these
// headers never drag CUDA into a CPU-only build.
#pragma once

#if defined(__CUDACC__)
#define CARF_HOST_DEVICE __host__ __device__
#else
#define CARF_HOST_DEVICE
#endif

// Always inlined, also in unoptimised builds: for templates that the CPU tile
// kernels instantiate with vector types in both their baseline and their AVX2
// unit, so that no out-of-line copy compiled for AVX2 can be shared with the
// baseline code.
#if defined(__CUDACC__)
#define CARF_FORCE_INLINE __forceinline__
#elif defined(__GNUC__)
#define CARF_FORCE_INLINE inline __attribute__((always_inline))
#else
#define CARF_FORCE_INLINE inline
#endif
