// The referring field's forward and backward passes (design notes §6,
// docs/refer.md), split into the query-independent Gaussian branch and the
// per-query interaction:
//
//   GaussiansForward     G = MLP_f(F), P = normalise(MLP_p(x))       N x d each
//   InteractionForward   g = LayerNorm(softmax_L(S) V + G) for word embeddings E (L x d),
//                        kept only as g ebar (and projections): all passes of a step at once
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

// One pass of the interaction: the words that enter (set by the caller) and
// its per-Gaussian outputs. H, its LayerNorm and g (N x d each) are never
// kept: they are recomputed per tile where they are needed, so a step over
// many passes streams the N x d Gaussian matrices once per phase.
template <typename T>
struct InteractionTape {
  // Inputs.
  Mat<T> E;      // L x d word embeddings
  Mat<T> units;  // d x U directions g is projected on (the contrastive ranking); U = 0: none
  // Filled by the forward.
  Eigen::Index word0 = 0;  // first row of the pass's words in the stack
  RowVec<T> ebar;          // the text direction (set by the caller: FieldObjective::AddQueryPasses): base = g ebar
  ColVec<T> rstd;          // N: 1 / sqrt(var + eps) of H = B V + G
  ColVec<T> base;          // N: g ebar
  GrowMat<T> proj;         // N x U: g units
  ColVec<T> gnorm;         // N: |g| (with units only)
  Eigen::Index words() const { return E.rows(); }
};

// What the forward keeps of all passes at once, their words stacked (W in
// all): every product that is linear in the words runs once over the stack,
// as one GEMM per tile whose inner or outer size is W rather than one pass's
// few words.
template <typename T>
struct InteractionStack {
  Mat<T> E;                  // W x d
  GrowMat<T> exp_scores;     // N x W: exp(E G^T - max over Gaussians), transposed
  RowVec<T> inv_sum;         // W: 1 / sum over Gaussians (A = exp_scores * inv_sum)
  Mat<T> AP, K, V, Kq, Kqp;  // W x d
  RowVec<T> c;               // W: K bq
  GrowMat<T> B;              // N x W: softmax over each pass's words
  Eigen::Index words() const { return E.rows(); }
};

// The backward's input and outputs for one pass: dL/dg_i = dm_i ebar, plus
// `share` on the rows `extra` (the contrastive pooling), formed tile by tile.
template <typename T>
struct InteractionGrad {
  const InteractionTape<T>* tape = nullptr;
  const ColVec<T>* dm = nullptr;  // dL/dbase (N)
  std::vector<size_t> extra;      // ascending
  RowVec<T> share;
  Mat<T>* dE = nullptr;           // L x d, added into
  RowVec<T> debar;                // output: dL/debar through base = sum_i dm_i g_i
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
  // All passes of a step at once: every phase walks the Gaussians tile by tile
  // and runs each pass on the tile while it is in cache.
  void InteractionForward(const T* params, const GaussianTape<T>& gt, const std::vector<InteractionTape<T>*>& passes,
                          InteractionStack<T>* stack);
  // Adds into dG, dP (N x d), each pass's dE and the interaction's weights in
  // grads (a full gradient vector); fills each pass's debar.
  void InteractionBackward(const T* params, const GaussianTape<T>& gt, const InteractionStack<T>& stack,
                           std::vector<InteractionGrad<T>>& passes, Mat<T>* dG, Mat<T>* dP, T* grads);
  // Rows `rows` of g (rows.size() x d) of a pass, recomputed from its tape.
  void InteractionRows(const T* params, const GaussianTape<T>& gt, const InteractionStack<T>& stack,
                       const InteractionTape<T>& tape, const std::vector<size_t>& rows, Mat<T>* g) const;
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
    // Sums over the block's Gaussians, stacked over the words (W).
    RowVec<T> max, sum, dc;
    Mat<T> AP, dKq, dKqp, dV, dE;
    std::vector<RowVec<T>> debar;  // per pass
    std::vector<T> dm_sum;         // per pass
    Mat<T> draw;
    // Tile scratch (kTile rows).
    Mat<T> dS, A, dA;              // kTile x W
    Mat<T> H, xhat, dy, dH, dB;    // kTile x d (dB: x L)
    // A pass's rows of the tile that carry a gradient, gathered (backward).
    std::vector<Eigen::Index> active;
    std::vector<char> pooled;
    Mat<T> Bc, Gc;
    ColVec<T> dmc;
    std::vector<T> rstdc;
    RowVec<T> dgamma, dbeta;
    MlpScratch<T> mlp;
    Mat<T> dx;
  };
  const FieldLayout* layout_;
  BlockPartition part_;
  size_t mlp_begin_ = 0, mlp_end_ = 0;
  std::vector<Block> blocks_;
  MlpScratch<T> small_;
};

}  // namespace carf::refer
