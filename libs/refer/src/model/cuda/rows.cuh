// Device helpers of the field's row-wise kernels (internal): a warp per row
// and sums that every lane receives, and a block's sum in double.
#pragma once

#include "carf/core/cuda_memory.h"

namespace carf::refer::cuda {

constexpr int kRowsPerBlock = 8;  // warps of a 256-thread block, one row each
constexpr int kSumThreads = 256;

// The row of the calling warp and its lane.
__device__ __forceinline__ size_t WarpRow() {
  return static_cast<size_t>(blockIdx.x) * kRowsPerBlock + threadIdx.x / 32;
}
__device__ __forceinline__ int Lane() { return static_cast<int>(threadIdx.x % 32); }

// The sum over the warp's lanes, in every lane.
__device__ __forceinline__ float WarpAllSum(float v) {
  for (int o = 16; o > 0; o /= 2) v += __shfl_xor_sync(0xffffffffu, v, o);
  return v;
}

// The block's sum of v (kSumThreads threads), written by thread 0 to *out.
__device__ __forceinline__ void BlockSumTo(double v, double* out) {
  __shared__ double partial[kSumThreads];
  partial[threadIdx.x] = v;
  __syncthreads();
  for (int s = kSumThreads / 2; s > 0; s /= 2) {
    if (static_cast<int>(threadIdx.x) < s) partial[threadIdx.x] += partial[threadIdx.x + s];
    __syncthreads();
  }
  if (threadIdx.x == 0) *out = partial[0];
}

inline unsigned RowBlocks(size_t rows) { return static_cast<unsigned>((rows + kRowsPerBlock - 1) / kRowsPerBlock); }

}  // namespace carf::refer::cuda
