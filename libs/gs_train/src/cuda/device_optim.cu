// Element-wise pretraining kernels on the device: the densification
// statistics (densify.h's DensifyStats::Accumulate) and a finiteness test
// (Adam is libs/fitting's device_adam.cu).
//
// Work mapping: one thread per value (finiteness) or per Gaussian
// (statistics), blocks of 256; each thread writes only its own entries (the
// finiteness flag is one word that any thread may set).
#include "carf/core/cuda_memory.h"
#include "cuda/device_kernels.h"

namespace carf::gs_train::cuda {

using carf::cuda::BlocksFor;
using carf::cuda::DeviceBuffer;

namespace {

__global__ void StatsKernel(size_t n, const float* __restrict__ grad_means2d, const int* __restrict__ radii,
                            float hw, float hh, float* __restrict__ grad_accum, int32_t* __restrict__ denom,
                            float* __restrict__ max_radii) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n || radii[i] <= 0) return;
  const float gx = __fmul_rn(grad_means2d[2 * i], hw), gy = __fmul_rn(grad_means2d[2 * i + 1], hh);
  grad_accum[i] += sqrtf(__fadd_rn(__fmul_rn(gx, gx), __fmul_rn(gy, gy)));
  denom[i] += 1;
  max_radii[i] = fmaxf(max_radii[i], static_cast<float>(radii[i]));
}

__global__ void FiniteKernel(const float* __restrict__ values, size_t n, unsigned* __restrict__ bad) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  if ((__float_as_uint(values[i]) & 0x7f800000u) == 0x7f800000u) *bad = 1u;
}

}  // namespace

void DeviceAccumulateStats(size_t n, const float* grad_means2d, const int* radii, int width, int height,
                           float* grad_accum, int32_t* denom, float* max_radii) {
  if (n == 0) return;
  CARF_LAUNCH(StatsKernel, BlocksFor(n), 256)(n, grad_means2d, radii, 0.5f * width, 0.5f * height, grad_accum, denom,
                                     max_radii);
  CARF_CUDA_CHECK_LAUNCH("StatsKernel");
}

bool DeviceAllFinite(const DeviceSpan* spans, size_t num_spans) {
  static thread_local DeviceBuffer<unsigned> flag;
  flag.Zero(1);
  for (size_t k = 0; k < num_spans; ++k) {
    if (spans[k].count == 0) continue;
    CARF_LAUNCH(FiniteKernel, BlocksFor(spans[k].count), 256)(spans[k].values, spans[k].count, flag.data());
    CARF_CUDA_CHECK_LAUNCH("FiniteKernel");
  }
  unsigned bad = 0;
  flag.Download(&bad, 1);
  return bad == 0;
}

}  // namespace carf::gs_train::cuda
