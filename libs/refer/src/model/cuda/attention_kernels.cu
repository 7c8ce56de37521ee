// The cross-attention's row-wise steps between its cuBLAS products
// (interaction.cc's tile loop bodies): the softmax over Gaussians of each
// word's scores, each pass's softmax over its words, the residual's
// LayerNorm reduced to the logit and ranking projections, their backward,
// and the pooled rows of the contrastive loss.
//
// Work mapping: one block per word row for the softmax over Gaussians (a
// reduction over n); one thread per Gaussian for the softmax over a pass's
// few words; one warp per Gaussian for everything over its d values
// (LayerNorm, pooled rows), blocks of 256; one thread per element otherwise.
#include <cmath>

#include "model/cuda/field_kernels.h"
#include "model/cuda/rows.cuh"

namespace carf::refer::cuda {

using carf::cuda::BlocksFor;

namespace {

constexpr int kThreads = 256;

// The block's maximum / sum of v, in every thread.
__device__ float BlockAll(float v, bool max) {
  __shared__ float buf[kThreads];
  buf[threadIdx.x] = v;
  __syncthreads();
  for (int s = kThreads / 2; s > 0; s /= 2) {
    if (static_cast<int>(threadIdx.x) < s) {
      buf[threadIdx.x] = max ? fmaxf(buf[threadIdx.x], buf[threadIdx.x + s]) : buf[threadIdx.x] + buf[threadIdx.x + s];
    }
    __syncthreads();
  }
  const float out = buf[0];
  __syncthreads();  // buf is reused by the next call
  return out;
}

__global__ void SoftmaxGaussiansKernel(float* __restrict__ S, size_t n) {
  float* row = S + static_cast<size_t>(blockIdx.x) * n;
  float m = -INFINITY;
  for (size_t i = threadIdx.x; i < n; i += kThreads) m = fmaxf(m, row[i]);
  m = BlockAll(m, true);
  float sum = 0;
  for (size_t i = threadIdx.x; i < n; i += kThreads) {
    const float e = expf(row[i] - m);
    row[i] = e;
    sum += e;
  }
  const float inv = 1.0f / BlockAll(sum, false);
  for (size_t i = threadIdx.x; i < n; i += kThreads) row[i] *= inv;
}

__global__ void SoftmaxGaussiansBackwardKernel(const float* __restrict__ A, float* __restrict__ dA,
                                               const float* __restrict__ dots, size_t W, size_t n) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= W * n) return;
  dA[i] = A[i] * (dA[i] - dots[i / n]);
}

__global__ void SoftmaxWordsKernel(float* __restrict__ B, size_t n, int W, int word0, int L,
                                   const float* __restrict__ c, float scale) {
  const size_t r = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (r >= n) return;
  float* row = B + r * W + word0;
  float m = -INFINITY;
  for (int l = 0; l < L; ++l) {
    row[l] = (row[l] + c[word0 + l]) * scale;
    m = fmaxf(m, row[l]);
  }
  float sum = 0;
  for (int l = 0; l < L; ++l) {
    row[l] = expf(row[l] - m);
    sum += row[l];
  }
  for (int l = 0; l < L; ++l) row[l] /= sum;
}

__global__ void SoftmaxWordsBackwardKernel(const float* __restrict__ B, float* __restrict__ dS, size_t n, int W,
                                           int word0, int L, float scale) {
  const size_t r = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (r >= n) return;
  const float* b = B + r * W + word0;
  float* ds = dS + r * W + word0;
  float dot = 0;
  for (int l = 0; l < L; ++l) dot += b[l] * ds[l];
  for (int l = 0; l < L; ++l) ds[l] = b[l] * (ds[l] - dot) * scale;
}

// The mean of a row of d values (every lane).
__device__ void RowMean(const float* h, int d, float* mean) {
  float s = 0;
  for (int j = Lane(); j < d; j += 32) s += h[j];
  *mean = WarpAllSum(s) / static_cast<float>(d);
}

__global__ void LayerNormForwardKernel(const float* __restrict__ H, size_t n, int d, float eps,
                                       const float* __restrict__ gamma, const float* __restrict__ beta,
                                       const float* __restrict__ ebar, const float* __restrict__ units, int U,
                                       float* __restrict__ rstd_out, float* __restrict__ base,
                                       float* __restrict__ proj, float* __restrict__ gnorm) {
  const size_t r = WarpRow();
  if (r >= n) return;
  const float* h = H + r * d;
  float mean;
  RowMean(h, d, &mean);
  float var = 0;
  for (int j = Lane(); j < d; j += 32) var += (h[j] - mean) * (h[j] - mean);
  const float rstd = 1.0f / sqrtf(WarpAllSum(var) / static_cast<float>(d) + eps);
  float b = 0, sq = 0;
  for (int j = Lane(); j < d; j += 32) {
    const float g = (h[j] - mean) * rstd * gamma[j] + beta[j];
    b += g * ebar[j];
    sq += g * g;
  }
  b = WarpAllSum(b);
  for (int u = 0; u < U; ++u) {
    float p = 0;
    for (int j = Lane(); j < d; j += 32) p += ((h[j] - mean) * rstd * gamma[j] + beta[j]) * units[j * U + u];
    p = WarpAllSum(p);
    if (Lane() == 0) proj[r * U + u] = p;
  }
  if (U > 0) sq = WarpAllSum(sq);
  if (Lane() == 0) {
    rstd_out[r] = rstd;
    base[r] = b;
    if (U > 0) gnorm[r] = sqrtf(sq);
  }
}

__global__ void LayerNormBackwardKernel(float* __restrict__ H, size_t n, int d, const float* __restrict__ rstd_in,
                                        const float* __restrict__ gamma, const float* __restrict__ ebar,
                                        const float* __restrict__ dm_in, const float* __restrict__ mark_in,
                                        const float* __restrict__ share, float* __restrict__ dH,
                                        float* __restrict__ dG) {
  const size_t r = WarpRow();
  if (r >= n) return;
  float* h = H + r * d;
  float mean;
  RowMean(h, d, &mean);
  const float rstd = rstd_in[r], dm = dm_in[r];
  const float mark = share ? mark_in[r] : 0.0f;
  // dxhat = dy gamma, dy = dm ebar + mark share.
  float sd = 0, sdx = 0;
  for (int j = Lane(); j < d; j += 32) {
    const float xhat = (h[j] - mean) * rstd;
    const float dy = dm * ebar[j] + (share ? mark * share[j] : 0.0f);
    const float dxh = dy * gamma[j];
    sd += dxh;
    sdx += dxh * xhat;
  }
  const float mean_d = WarpAllSum(sd) / static_cast<float>(d);
  const float mean_dx = WarpAllSum(sdx) / static_cast<float>(d);
  for (int j = Lane(); j < d; j += 32) {
    const float xhat = (h[j] - mean) * rstd;
    const float dy = dm * ebar[j] + (share ? mark * share[j] : 0.0f);
    const float g = (dy * gamma[j] - mean_d - xhat * mean_dx) * rstd;
    dH[r * d + j] = g;
    dG[r * d + j] += g;
    h[j] = xhat;
  }
}

__global__ void PooledRowsKernel(const uint32_t* __restrict__ top, size_t k, const float* __restrict__ B, int W,
                                 int word0, int L, const float* __restrict__ V, const float* __restrict__ G,
                                 const float* __restrict__ rstd, int d, const float* __restrict__ gamma,
                                 const float* __restrict__ beta, float* __restrict__ pooled) {
  const size_t j = WarpRow();
  if (j >= k) return;
  const size_t r = top[j];
  const float* b = B + r * W + word0;
  float* out = pooled + j * d;
  // h = B V + G into the output row, then normalised in place.
  float s = 0;
  for (int c = Lane(); c < d; c += 32) {
    float h = G[r * d + c];
    for (int l = 0; l < L; ++l) h += b[l] * V[static_cast<size_t>(l) * d + c];
    out[c] = h;
    s += h;
  }
  const float mean = WarpAllSum(s) / static_cast<float>(d);
  for (int c = Lane(); c < d; c += 32) out[c] = (out[c] - mean) * rstd[r] * gamma[c] + beta[c];
}

}  // namespace

void SoftmaxOverGaussians(float* S, size_t W, size_t n) {
  if (W == 0 || n == 0) return;
  CARF_LAUNCH(SoftmaxGaussiansKernel, static_cast<unsigned>(W), kThreads)(S, n);
  CARF_CUDA_CHECK_LAUNCH("SoftmaxGaussiansKernel");
}

void SoftmaxOverGaussiansBackward(const float* A, float* dA, const float* dots, size_t W, size_t n) {
  if (W * n == 0) return;
  CARF_LAUNCH(SoftmaxGaussiansBackwardKernel, BlocksFor(W * n), 256)(A, dA, dots, W, n);
  CARF_CUDA_CHECK_LAUNCH("SoftmaxGaussiansBackwardKernel");
}

void SoftmaxOverWords(float* B, size_t n, int W, int word0, int L, const float* c, float scale) {
  if (n == 0 || L == 0) return;
  CARF_LAUNCH(SoftmaxWordsKernel, BlocksFor(n), 256)(B, n, W, word0, L, c, scale);
  CARF_CUDA_CHECK_LAUNCH("SoftmaxWordsKernel");
}

void SoftmaxOverWordsBackward(const float* B, float* dS, size_t n, int W, int word0, int L, float scale) {
  if (n == 0 || L == 0) return;
  CARF_LAUNCH(SoftmaxWordsBackwardKernel, BlocksFor(n), 256)(B, dS, n, W, word0, L, scale);
  CARF_CUDA_CHECK_LAUNCH("SoftmaxWordsBackwardKernel");
}

void LayerNormForward(const float* H, size_t n, int d, float eps, const float* gamma, const float* beta,
                      const float* ebar, const float* units, int U, float* rstd, float* base, float* proj,
                      float* gnorm) {
  if (n == 0) return;
  CARF_LAUNCH(LayerNormForwardKernel, RowBlocks(n), 256)(H, n, d, eps, gamma, beta, ebar, units, U, rstd, base, proj,
                                                         gnorm);
  CARF_CUDA_CHECK_LAUNCH("LayerNormForwardKernel");
}

void LayerNormBackward(float* H, size_t n, int d, const float* rstd, const float* gamma, const float* ebar,
                       const float* dm, const float* mark, const float* share, float* dH, float* dG) {
  if (n == 0) return;
  CARF_LAUNCH(LayerNormBackwardKernel, RowBlocks(n), 256)(H, n, d, rstd, gamma, ebar, dm, mark, share, dH, dG);
  CARF_CUDA_CHECK_LAUNCH("LayerNormBackwardKernel");
}

void PooledRows(const uint32_t* top, size_t k, const float* B, int W, int word0, int L, const float* V,
                const float* G, const float* rstd, int d, const float* gamma, const float* beta, float* pooled) {
  if (k == 0) return;
  CARF_LAUNCH(PooledRowsKernel, RowBlocks(k), 256)(top, k, B, W, word0, L, V, G, rstd, d, gamma, beta, pooled);
  CARF_CUDA_CHECK_LAUNCH("PooledRowsKernel");
}

}  // namespace carf::refer::cuda
