#include "carf/refer/field_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "carf/core/thread_pool.h"

namespace carf::refer {

namespace {

using Index = Eigen::Index;

template <typename T>
constexpr T kNormEps = T(1e-12);  // F.normalize's floor on the norm

}  // namespace

template <typename T>
FieldModel<T>::FieldModel(const FieldLayout& layout, int num_blocks) : layout_(&layout) {
  if (num_blocks <= 0) num_blocks = ThreadPool::Global().num_threads();
  // Blocks of fewer than 32 Gaussians are not worth a thread.
  const int useful = static_cast<int>(std::max<size_t>(1, layout.num_gaussians / 32));
  part_ = BlockPartition(layout.num_gaussians, std::min(num_blocks, useful));
  mlp_begin_ = layout.shared_begin();
  mlp_end_ = layout.q.w;  // the feature and position MLPs come right after the features
  blocks_.resize(static_cast<size_t>(part_.blocks));
  for (Block& b : blocks_) b.mlp_grads.assign(mlp_end_ - mlp_begin_, T(0));
}

template <typename T>
void FieldModel<T>::GaussiansForward(const T* params, const Mat<T>& positions, GaussianTape<T>* tape) {
  const FieldLayout& l = *layout_;
  const size_t n = l.num_gaussians;
  const int f = l.config.feature_dim;
  tape->feature.Resize(l.feature_mlp, n);
  tape->position.Resize(l.position_mlp, n);
  tape->P.resize(static_cast<Index>(n), l.config.dim);
  tape->norms.resize(static_cast<Index>(n));
  tape->F = ConstMatMap<T>(params + l.features, static_cast<Index>(n), f);
  ForEachBlock(part_, [&](int b) {
    const size_t r0 = part_.begin(b), r1 = part_.end(b);
    if (r0 == r1) return;
    MlpForward(l.feature_mlp, params, tape->F, r0, r1, &tape->feature);
    MlpForward(l.position_mlp, params, positions, r0, r1, &tape->position);
    const Mat<T>& raw = tape->position.output();
    for (size_t r = r0; r < r1; ++r) {
      const Index i = static_cast<Index>(r);
      const T norm = raw.row(i).norm();
      tape->norms[i] = norm;
      tape->P.row(i) = raw.row(i) / std::max(norm, kNormEps<T>);
    }
  });
}

template <typename T>
void FieldModel<T>::GaussiansBackward(const T* params, const Mat<T>& positions, const GaussianTape<T>& gt,
                                      const Mat<T>& dG, const Mat<T>& dP, T* grads) {
  const FieldLayout& l = *layout_;
  const int f = l.config.feature_dim;
  const size_t n = l.num_gaussians;
  MatMap<T> dfeatures(grads + l.features, static_cast<Index>(n), f);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    std::fill(blk.mlp_grads.begin(), blk.mlp_grads.end(), T(0));
    const size_t r0 = part_.begin(b), r1 = part_.end(b);
    const Index i0 = static_cast<Index>(r0), rows = static_cast<Index>(r1 - r0);
    if (rows == 0) return;
    // Through the normalisation: dq = (dp - p (p . dp)) / |q|.
    blk.draw.resize(rows, l.config.dim);
    for (Index i = 0; i < rows; ++i) {
      const Index r = i0 + i;
      const T norm = gt.norms[r];
      if (norm > kNormEps<T>) {
        const T pd = gt.P.row(r).dot(dP.row(r));
        blk.draw.row(i) = (dP.row(r) - gt.P.row(r) * pd) / norm;
      } else {
        blk.draw.row(i) = dP.row(r) / kNormEps<T>;
      }
    }
    MlpBackward<T>(l.position_mlp, params, positions, gt.position, r0, r1, blk.draw, blk.mlp_grads.data(), mlp_begin_,
                &blk.mlp, nullptr);
    MlpBackward<T>(l.feature_mlp, params, gt.F, gt.feature, r0, r1, dG.middleRows(i0, rows),
                blk.mlp_grads.data(), mlp_begin_, &blk.mlp, &blk.dx);
    dfeatures.middleRows(i0, rows) += blk.dx;
  });
  for (const Block& blk : blocks_) {
    T* out = grads + mlp_begin_;
    for (size_t k = 0; k < blk.mlp_grads.size(); ++k) out[k] += blk.mlp_grads[k];
  }
}

template <typename T>
void FieldModel<T>::SmallMlpForward(const MlpSlots& mlp, const T* params, const Mat<T>& x, MlpTape<T>* tape) const {
  tape->Resize(mlp, static_cast<size_t>(x.rows()));
  MlpForward(mlp, params, x, 0, static_cast<size_t>(x.rows()), tape);
}

template <typename T>
void FieldModel<T>::SmallMlpBackward(const MlpSlots& mlp, const T* params, const Mat<T>& x, const MlpTape<T>& tape,
                                     const Mat<T>& dy, T* grads, Mat<T>* dx) {
  MlpBackward<T>(mlp, params, x, tape, 0, static_cast<size_t>(x.rows()), dy, grads, 0, &small_, dx);
}

// InteractionForward / InteractionBackward live in interaction.cc.
template class FieldModel<float>;
template class FieldModel<double>;

}  // namespace carf::refer
