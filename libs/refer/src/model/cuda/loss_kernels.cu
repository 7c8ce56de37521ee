// The step's element-wise and reducing kernels: logits of a pass, the
// BCE-with-logits against a soft mask, the accumulation of the renders'
// gradients, the contrastive pooling's ranking keys and marks, and the
// gradient's norm, clip and sums.
//
// Work mapping: one thread per element, blocks of 256. Sums are formed per
// block (a tree in shared memory, in double) and the blocks' partial sums
// added in block order by one block (FinishSum): deterministic, and the same
// for every run on every device.
#include <cub/device/device_radix_sort.cuh>

#include <cmath>

#include "model/cuda/field_kernels.h"
#include "model/cuda/rows.cuh"

namespace carf::refer::cuda {

using carf::cuda::BlocksFor;

namespace {

__device__ __forceinline__ size_t Index() { return blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x; }

// objective.cc's SoftplusT and Sigmoid, in float.
__device__ __forceinline__ float Softplus(float x) { return x > 0.0f ? x + log1pf(expf(-x)) : log1pf(expf(x)); }
__device__ __forceinline__ float SigmoidF(float x) {
  return x >= 0.0f ? 1.0f / (1.0f + expf(-x)) : expf(x) / (1.0f + expf(x));
}

__global__ void FinishSumKernel(const double* __restrict__ partials, size_t blocks, double* __restrict__ out) {
  double s = 0;
  for (size_t b = threadIdx.x; b < blocks; b += kSumThreads) s += partials[b];
  BlockSumTo(s, out);
}

__global__ void OffsetLogitsKernel(const float* __restrict__ base, float offset, size_t n, float* __restrict__ out) {
  const size_t i = Index();
  if (i < n) out[i] = base[i] + offset;
}

__global__ void BceKernel(const float* __restrict__ image, const float* __restrict__ mask, size_t pixels, float scale,
                          float* __restrict__ dimage, double* __restrict__ partials) {
  const size_t p = Index();
  double v = 0;
  if (p < pixels) {
    const float m = image[p], y = mask[p];
    v = static_cast<double>(Softplus(m) - y * m);
    if (dimage) dimage[p] = (SigmoidF(m) - y) * scale;
  }
  BlockSumTo(v, partials + blockIdx.x);
}

__global__ void AccumulateKernel(const float* __restrict__ dl, size_t n, float* __restrict__ dm,
                                 double* __restrict__ partials) {
  const size_t i = Index();
  double v = 0;
  if (i < n) {
    dm[i] += dl[i];
    v = dl[i];
  }
  BlockSumTo(v, partials + blockIdx.x);
}

__global__ void PoolingKeysKernel(const float* __restrict__ proj, int U, const float* __restrict__ gnorm, size_t n,
                                  bool lerf, uint32_t* __restrict__ keys, uint32_t* __restrict__ rows) {
  const size_t i = Index();
  if (i >= n) return;
  float worst = -INFINITY;
  for (int c = 1; c < U; ++c) worst = fmaxf(worst, proj[i * U + c]);
  const float s = (proj[i * U] - (lerf ? worst : 0.0f)) / fmaxf(gnorm[i], 1e-12f);
  // Float bits in ascending order (negatives flipped), then complemented:
  // ascending keys are descending scores; the stable sort keeps ties in index order.
  uint32_t u = __float_as_uint(s);
  u = (u & 0x80000000u) ? ~u : (u | 0x80000000u);
  keys[i] = ~u;
  rows[i] = static_cast<uint32_t>(i);
}

__global__ void MarkKernel(const uint32_t* __restrict__ top, size_t k, float* __restrict__ mark) {
  const size_t j = Index();
  if (j < k) mark[top[j]] = 1.0f;
}

__global__ void SumSquaresKernel(const float* __restrict__ x, size_t n, double* __restrict__ partials) {
  const size_t i = Index();
  const double v = i < n ? static_cast<double>(x[i]) : 0.0;
  BlockSumTo(v * v, partials + blockIdx.x);
}

__global__ void ScaleKernel(float* __restrict__ x, size_t n, float s) {
  const size_t i = Index();
  if (i < n) x[i] *= s;
}

__global__ void AddKernel(const float* __restrict__ x, size_t n, float* __restrict__ y) {
  const size_t i = Index();
  if (i < n) y[i] += x[i];
}

}  // namespace

size_t SumBlocks(size_t n) { return BlocksFor(n, kSumThreads); }

void FinishSum(const double* partials, size_t blocks, double* out) {
  CARF_LAUNCH(FinishSumKernel, 1, kSumThreads)(partials, blocks, out);
  CARF_CUDA_CHECK_LAUNCH("FinishSumKernel");
}

void OffsetLogits(const float* base, float offset, size_t n, float* logits) {
  if (n == 0) return;
  CARF_LAUNCH(OffsetLogitsKernel, BlocksFor(n), 256)(base, offset, n, logits);
  CARF_CUDA_CHECK_LAUNCH("OffsetLogitsKernel");
}

void BinaryCrossEntropy(const float* image, const float* mask, size_t pixels, float scale, float* dimage,
                        double* partials) {
  if (pixels == 0) return;
  CARF_LAUNCH(BceKernel, BlocksFor(pixels, kSumThreads), kSumThreads)(image, mask, pixels, scale, dimage, partials);
  CARF_CUDA_CHECK_LAUNCH("BceKernel");
}

void AccumulateDlogits(const float* dlogits, size_t n, float* dm, double* partials) {
  if (n == 0) return;
  CARF_LAUNCH(AccumulateKernel, BlocksFor(n, kSumThreads), kSumThreads)(dlogits, n, dm, partials);
  CARF_CUDA_CHECK_LAUNCH("AccumulateKernel");
}

void PoolingKeys(const float* proj, int U, const float* gnorm, size_t n, bool lerf, uint32_t* keys, uint32_t* rows) {
  if (n == 0) return;
  CARF_LAUNCH(PoolingKeysKernel, BlocksFor(n), 256)(proj, U, gnorm, n, lerf, keys, rows);
  CARF_CUDA_CHECK_LAUNCH("PoolingKeysKernel");
}

void SortKeys(const uint32_t* keys, uint32_t* keys_sorted, const uint32_t* rows, uint32_t* rows_sorted, size_t n) {
  static thread_local carf::cuda::DeviceBuffer<uint8_t> scratch;
  size_t bytes = 0;
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, bytes, keys, keys_sorted, rows, rows_sorted, n));
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(scratch.Reserve(bytes), bytes, keys, keys_sorted, rows,
                                                  rows_sorted, n));
}

void MarkRows(const uint32_t* top, size_t k, float* mark) {
  if (k == 0) return;
  CARF_LAUNCH(MarkKernel, BlocksFor(k), 256)(top, k, mark);
  CARF_CUDA_CHECK_LAUNCH("MarkKernel");
}

void SumSquares(const float* x, size_t n, double* partials) {
  if (n == 0) return;
  CARF_LAUNCH(SumSquaresKernel, BlocksFor(n, kSumThreads), kSumThreads)(x, n, partials);
  CARF_CUDA_CHECK_LAUNCH("SumSquaresKernel");
}

void Scale(float* x, size_t n, float s) {
  if (n == 0) return;
  CARF_LAUNCH(ScaleKernel, BlocksFor(n), 256)(x, n, s);
  CARF_CUDA_CHECK_LAUNCH("ScaleKernel");
}

void Add(const float* x, size_t n, float* y) {
  if (n == 0) return;
  CARF_LAUNCH(AddKernel, BlocksFor(n), 256)(x, n, y);
  CARF_CUDA_CHECK_LAUNCH("AddKernel");
}

}  // namespace carf::refer::cuda
