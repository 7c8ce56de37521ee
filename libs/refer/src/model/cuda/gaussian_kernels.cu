// The Gaussian branch's row-wise steps between its cuBLAS products (the MLP
// layers' bias and ReLU, the position embedding's normalisation) and their
// backward. Work mapping: one thread per element (bias, ReLU), one warp per
// Gaussian (normalisation: a sum over its d values), blocks of 256.
#include <cmath>

#include "model/cuda/field_kernels.h"
#include "model/cuda/rows.cuh"

namespace carf::refer::cuda {

using carf::cuda::BlocksFor;

namespace {

constexpr float kNormEps = 1e-12f;  // F.normalize's floor on the norm

__global__ void BiasReluKernel(float* __restrict__ y, const float* __restrict__ bias, size_t rows, int cols,
                               bool relu) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= rows * static_cast<size_t>(cols)) return;
  float v = y[i];
  if (bias) v += bias[i % static_cast<size_t>(cols)];
  y[i] = relu ? fmaxf(v, 0.0f) : v;
}

__global__ void ReluMaskKernel(float* __restrict__ dy, const float* __restrict__ y, size_t n) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i < n && !(y[i] > 0.0f)) dy[i] = 0.0f;
}

__global__ void NormaliseKernel(const float* __restrict__ raw, size_t n, int d, float* __restrict__ P,
                                float* __restrict__ norms) {
  const size_t r = WarpRow();
  if (r >= n) return;
  const float* x = raw + r * d;
  float sq = 0;
  for (int j = Lane(); j < d; j += 32) sq += x[j] * x[j];
  const float norm = sqrtf(WarpAllSum(sq));
  const float inv = 1.0f / fmaxf(norm, kNormEps);
  for (int j = Lane(); j < d; j += 32) P[r * d + j] = x[j] * inv;
  if (Lane() == 0) norms[r] = norm;
}

__global__ void NormaliseBackwardKernel(const float* __restrict__ dP, const float* __restrict__ P,
                                        const float* __restrict__ norms, size_t n, int d, float* __restrict__ draw) {
  const size_t r = WarpRow();
  if (r >= n) return;
  const float norm = norms[r];
  const float* dp = dP + r * d;
  const float* p = P + r * d;
  float dot = 0;
  for (int j = Lane(); j < d; j += 32) dot += p[j] * dp[j];
  dot = WarpAllSum(dot);
  for (int j = Lane(); j < d; j += 32) {
    draw[r * d + j] = norm > kNormEps ? (dp[j] - p[j] * dot) / norm : dp[j] / kNormEps;
  }
}

}  // namespace

void BiasRelu(float* y, const float* bias, size_t rows, int cols, bool relu) {
  const size_t n = rows * static_cast<size_t>(cols);
  if (n == 0 || (!bias && !relu)) return;
  CARF_LAUNCH(BiasReluKernel, BlocksFor(n), 256)(y, bias, rows, cols, relu);
  CARF_CUDA_CHECK_LAUNCH("BiasReluKernel");
}

void ReluMask(float* dy, const float* y, size_t n) {
  if (n == 0) return;
  CARF_LAUNCH(ReluMaskKernel, BlocksFor(n), 256)(dy, y, n);
  CARF_CUDA_CHECK_LAUNCH("ReluMaskKernel");
}

void NormaliseRows(const float* raw, size_t n, int d, float* P, float* norms) {
  if (n == 0) return;
  CARF_LAUNCH(NormaliseKernel, RowBlocks(n), 256)(raw, n, d, P, norms);
  CARF_CUDA_CHECK_LAUNCH("NormaliseKernel");
}

void NormaliseRowsBackward(const float* dP, const float* P, const float* norms, size_t n, int d, float* draw) {
  if (n == 0) return;
  CARF_LAUNCH(NormaliseBackwardKernel, RowBlocks(n), 256)(dP, P, norms, n, d, draw);
  CARF_CUDA_CHECK_LAUNCH("NormaliseBackwardKernel");
}

}  // namespace carf::refer::cuda
