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
