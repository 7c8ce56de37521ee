// Launchers of the referring field's device kernels (internal; CUDA builds).
// Host-visible: raw device pointers, no CUDA types; each launches on the
// default stream. Matrices are row-major; n is the number of Gaussians, d
// the field's width, W the step's stacked words, U a pass's ranking units.
// The products between matrices go through cuBLAS (blas.h); these kernels
// are the row-wise steps between them, each the CPU model's loop body
// (field_model.cc, interaction.cc, objective.cc) with one warp per row of d
// values or one thread per element.
#pragma once

#include <cstddef>
#include <cstdint>

namespace carf::refer::cuda {

// --- Gaussian branch (gaussian_kernels.cu) ---
// y (rows x cols) += bias (if non-null), then max(y, 0) when relu.
void BiasRelu(float* y, const float* bias, size_t rows, int cols, bool relu);
// dy = 0 where y <= 0 (the ReLU's backward), n values.
void ReluMask(float* dy, const float* y, size_t n);
// P = raw / max(|raw|, 1e-12) per row, norms = |raw|.
void NormaliseRows(const float* raw, size_t n, int d, float* P, float* norms);
// draw = (dP - P (P . dP)) / |raw| (or dP / 1e-12 for a null row).
void NormaliseRowsBackward(const float* dP, const float* P, const float* norms, size_t n, int d, float* draw);

// --- Cross-attention (attention_kernels.cu) ---
// Each row of S (W x n) becomes the softmax over its n entries, in place.
void SoftmaxOverGaussians(float* S, size_t W, size_t n);
// dS = A (dA - dots_w) per element of row w (W x n), in place of dA.
void SoftmaxOverGaussiansBackward(const float* A, float* dA, const float* dots, size_t W, size_t n);
// Columns [word0, word0 + L) of B (n x W): (B + c) scale, then softmax per row.
void SoftmaxOverWords(float* B, size_t n, int W, int word0, int L, const float* c, float scale);
// dS = B (dB - sum(B dB)) scale on the same columns (dB given in dS).
void SoftmaxOverWordsBackward(const float* B, float* dS, size_t n, int W, int word0, int L, float scale);
// H (n x d) = B V + G on entry: per row its LayerNorm's rstd, g = xhat gamma
// + beta, base = g . ebar, proj (n x U) = g units (units d x U) and gnorm = |g|
// (with U > 0). H is left as it was.
void LayerNormForward(const float* H, size_t n, int d, float eps, const float* gamma, const float* beta,
                      const float* ebar, const float* units, int U, float* rstd, float* base, float* proj,
                      float* gnorm);
// H = B V + G on entry, xhat on return; dy = dm ebar + mark share (share
// null: none); dH the LayerNorm's backward of dy; dG += dH.
void LayerNormBackward(float* H, size_t n, int d, const float* rstd, const float* gamma, const float* ebar,
                       const float* dm, const float* mark, const float* share, float* dH, float* dG);
// Rows top[0, k) of a pass's g into pooled (k x d), recomputed from B (n x
// W, the pass's columns [word0, word0 + L)), V (its L x d rows), G and rstd.
void PooledRows(const uint32_t* top, size_t k, const float* B, int W, int word0, int L, const float* V,
                const float* G, const float* rstd, int d, const float* gamma, const float* beta, float* pooled);

// --- Losses and reductions (loss_kernels.cu) ---
// Deterministic sums: kernels write per-block partial sums; FinishSum adds
// them in block order into *out (device). Partials hold SumBlocks(n) doubles.
size_t SumBlocks(size_t n);
void FinishSum(const double* partials, size_t blocks, double* out);
// logits = base + offset.
void OffsetLogits(const float* base, float offset, size_t n, float* logits);
// BCE-with-logits of image against mask (pixels): partial sums of
// softplus(m) - y m; dimage = (sigmoid(m) - y) scale when non-null.
void BinaryCrossEntropy(const float* image, const float* mask, size_t pixels, float scale, float* dimage,
                        double* partials);
// dm += dlogits; partial sums of dlogits.
void AccumulateDlogits(const float* dlogits, size_t n, float* dm, double* partials);
// Ranking keys of the contrastive pooling: score (proj_0 - [lerf] max_c>0
// proj_c) / max(gnorm, 1e-12), as keys whose ascending order is the scores'
// descending one; values the row indices.
void PoolingKeys(const float* proj, int U, const float* gnorm, size_t n, bool lerf, uint32_t* keys,
                 uint32_t* rows);
// A stable sort of (key, row) pairs by key (CUB's radix sort).
void SortKeys(const uint32_t* keys, uint32_t* keys_sorted, const uint32_t* rows, uint32_t* rows_sorted, size_t n);
// mark (n, zeroed by the caller) = 1 at rows top[0, k).
void MarkRows(const uint32_t* top, size_t k, float* mark);
// Partial sums of x^2 (n values).
void SumSquares(const float* x, size_t n, double* partials);
// x *= s; y += x (n values).
void Scale(float* x, size_t n, float s);
void Add(const float* x, size_t n, float* y);

}  // namespace carf::refer::cuda
