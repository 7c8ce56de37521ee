// The referring field's forward and backward passes (design notes §6,
// docs/refer.md), split into the query-independent Gaussian branch and the
// per-query interaction:
//
//   GaussiansForward     G = MLP_f(F), P = normalise(MLP_p(x))       N x d each
//   InteractionForward   g = LayerNorm(softmax_L(S) V + G) for word embeddings E (L x d)
//   InteractionBackward  dg -> dG, dP (accumulated) and dE
//   GaussiansBackward    dG, dP -> dF and the MLP weights
//
// Work maps to threads by a fixed partition of the Gaussians into blocks
// (tensor.h): per-Gaussian rows are computed block by block in parallel, and
// every sum over Gaussians (the softmax over Gaussians, A P, dK, dV, the MLP
// weight gradients) is formed per block and added over blocks in block order,
// so results depend on the number of blocks, never on scheduling.
#pragma once

#include <cstddef>
#include <vector>

#include "carf/refer/field_params.h"
#include "carf/refer/layers.h"
#include "carf/refer/tensor.h"

namespace carf::refer {

template <typename T>
using ColVec = Eigen::Matrix<T, Eigen::Dynamic, 1>;

template <typename T>
struct GaussianTape {
  Mat<T> F;                      // N x feature_dim: the features, copied out of the flat vector
  MlpTape<T> feature, position;  // feature.output() is G; position.output() the raw P
  Mat<T> P;                      // normalised rows
  ColVec<T> norms;               // |raw P| per Gaussian
  const Mat<T>& G() const { return feature.output(); }
};

template <typename T>
struct InteractionTape {
  Mat<T> E;            // L x d word embeddings that entered
  GrowMat<T> exp_scores;  // N x L: exp(E G^T - max over Gaussians), transposed
  RowVec<T> inv_sum;   // L: 1 / sum over Gaussians (A = exp_scores * inv_sum)
  Mat<T> AP, K, V, Kq, Kqp;  // L x d
  RowVec<T> c;         // L: K bq
  GrowMat<T> B;        // N x L: softmax over words
  LayerNormTape<T> ln; // of H = B V + G (H itself is not kept)
  Mat<T> g;            // N x d
  int words() const { return static_cast<int>(E.rows()); }
};

template <typename T>
class FieldModel {
 public:
  // num_blocks <= 0: one block per pool thread.
  FieldModel(const FieldLayout& layout, int num_blocks = 0);

  const FieldLayout& layout() const { return *layout_; }
  const BlockPartition& partition() const { return part_; }

  // positions: N x 3, already normalised by the scene's centre and extent.
  void GaussiansForward(const T* params, const Mat<T>& positions, GaussianTape<T>* tape);
  void InteractionForward(const T* params, const GaussianTape<T>& gt, const Mat<T>& E, InteractionTape<T>* it);
  // dL/dg = dm ebar^T, plus `share` on the rows `extra` (the contrastive
  // pooling): formed tile by tile, never as an N x d matrix. Adds into dG, dP
  // (N x d) and dE (L x d), and into the interaction's weights in grads (a
  // full gradient vector).
  struct OutputGrad {
    const ColVec<T>* dm = nullptr;
    RowVec<T> ebar;
    std::vector<size_t> extra;  // ascending
    RowVec<T> share;
  };
  void InteractionBackward(const T* params, const GaussianTape<T>& gt, const InteractionTape<T>& it,
                           const OutputGrad& dg, Mat<T>* dG, Mat<T>* dP, Mat<T>* dE, T* grads);
  // Adds dF and the feature / position MLP weight gradients into grads.
  void GaussiansBackward(const T* params, const Mat<T>& positions, const GaussianTape<T>& gt, const Mat<T>& dG,
                         const Mat<T>& dP, T* grads);

  // A small MLP over a few rows on the calling thread (text and camera
  // branches): y = tape->output().
  void SmallMlpForward(const MlpSlots& mlp, const T* params, const Mat<T>& x, MlpTape<T>* tape) const;
  void SmallMlpBackward(const MlpSlots& mlp, const T* params, const Mat<T>& x, const MlpTape<T>& tape,
                        const Mat<T>& dy, T* grads, Mat<T>* dx);

 private:
  struct Block {
    AlignedVector<T> mlp_grads;  // [shared_begin, mlp_end) of the layout
    RowVec<T> max, sum, dc, dots;
    Mat<T> AP, dKq, dKqp, dV, dE;
    Mat<T> draw;
    // Tile scratch (kTile rows).
    Mat<T> H, dH, dy, dB, dS, A, dA;
    RowVec<T> dgamma, dbeta;
    MlpScratch<T> mlp;
    Mat<T> dx;
  };

  const FieldLayout* layout_;
  BlockPartition part_;
  size_t mlp_begin_ = 0, mlp_end_ = 0;
  std::vector<Block> blocks_;
  GrowMat<T> dA_;  // N x L
  MlpScratch<T> small_;
};

}  // namespace carf::refer
