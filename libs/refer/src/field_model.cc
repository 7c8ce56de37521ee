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
void FieldModel<T>::InteractionForward(const T* params, const GaussianTape<T>& gt, const Mat<T>& E,
                                       InteractionTape<T>* it) {
  const FieldLayout& l = *layout_;
  const Index n = static_cast<Index>(l.num_gaussians);
  const Index d = l.config.dim;
  const Index words = E.rows();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  it->E = E;
  it->exp_scores.Resize(n, words);
  it->B.Resize(n, words);
  MatMap<T> exp_scores = it->exp_scores.map();
  MatMap<T> B_all = it->B.map();
  it->H.resize(n, d);
  it->g.resize(n, d);
  it->ln.xhat.resize(n, d);
  it->ln.rstd.resize(n);

  // Softmax over Gaussians of E G^T, per word: block maxima, then exponentials,
  // sums and the unnormalised A P per block.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    const Index r0 = static_cast<Index>(part_.begin(b)), rows = static_cast<Index>(part_.size(b));
    blk.max.setConstant(words, -std::numeric_limits<T>::infinity());
    if (rows == 0) return;
    auto s = exp_scores.middleRows(r0, rows);
    s.noalias() = G.middleRows(r0, rows) * E.transpose();
    blk.max = s.colwise().maxCoeff();
  });
  RowVec<T> max = RowVec<T>::Constant(words, -std::numeric_limits<T>::infinity());
  for (const Block& blk : blocks_) max = max.cwiseMax(blk.max);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    const Index r0 = static_cast<Index>(part_.begin(b)), rows = static_cast<Index>(part_.size(b));
    blk.sum.setZero(words);
    blk.AP.setZero(words, d);
    if (rows == 0) return;
    auto s = exp_scores.middleRows(r0, rows);
    s = (s.rowwise() - max).array().exp().matrix();
    blk.sum = s.colwise().sum();
    blk.AP.noalias() = s.transpose() * P.middleRows(r0, rows);
  });
  RowVec<T> sum = RowVec<T>::Zero(words);
  it->AP.setZero(words, d);
  for (const Block& blk : blocks_) {
    sum += blk.sum;
    it->AP += blk.AP;
  }
  it->inv_sum = sum.cwiseInverse();
  it->AP = it->inv_sum.asDiagonal() * it->AP;

  // Keys, values and the query projections folded into the keys.
  ConstRowVecMap<T> bq(params + l.q.b, d), bk(params + l.k.b, d), bkp(params + l.kp.b, d), bv(params + l.v.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  it->K.noalias() = E * wk;
  it->K.noalias() += it->AP * wkp;
  it->K.rowwise() += bk + bkp;
  it->V.noalias() = E * wv;
  it->V.rowwise() += bv;
  it->Kq.noalias() = it->K * wq.transpose();
  it->Kqp.noalias() = it->K * wqp.transpose();
  it->c.noalias() = (it->K * bq.transpose()).transpose();

  // Per Gaussian: scores over words, softmax, values, residual, LayerNorm.
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  const T* gamma = params + l.ln_gamma;
  const T* beta = params + l.ln_beta;
  ForEachBlock(part_, [&](int b) {
    const Index r0 = static_cast<Index>(part_.begin(b)), rows = static_cast<Index>(part_.size(b));
    if (rows == 0) return;
    auto B = B_all.middleRows(r0, rows);
    B.noalias() = G.middleRows(r0, rows) * it->Kq.transpose();
    B.noalias() += P.middleRows(r0, rows) * it->Kqp.transpose();
    B.rowwise() += it->c;
    B *= scale;
    for (Index i = 0; i < rows; ++i) {
      auto row = B.row(i);
      row = (row.array() - row.maxCoeff()).exp().matrix();
      row /= row.sum();
    }
    auto H = it->H.middleRows(r0, rows);
    H.noalias() = B * it->V;
    H += G.middleRows(r0, rows);
    LayerNormForward(gamma, beta, l.config.layer_norm_eps, it->H, part_.begin(b), part_.end(b), &it->ln, &it->g);
  });
}

template <typename T>
void FieldModel<T>::InteractionBackward(const T* params, const GaussianTape<T>& gt, const InteractionTape<T>& it,
                                        const Mat<T>& dg, Mat<T>* dG, Mat<T>* dP, Mat<T>* dE, T* grads) {
  const FieldLayout& l = *layout_;
  const Index n = static_cast<Index>(l.num_gaussians);
  const Index d = l.config.dim;
  const Index words = it.E.rows();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  dH_.resize(n, d);
  dA_.Resize(n, words);
  MatMap<T> dA_all = dA_.map();
  const ConstMatMap<T> B_all = it.B.map();
  const ConstMatMap<T> exp_scores = it.exp_scores.map();
  T* dgamma = grads + l.ln_gamma;
  T* dbeta = grads + l.ln_beta;

  // Per Gaussian: LayerNorm, residual, values and the softmax over words; the
  // LayerNorm parameter gradients are sums over Gaussians too, so they go to
  // per-block rows first.
  std::vector<RowVec<T>> dgam(blocks_.size()), dbet(blocks_.size());
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    const size_t r0 = part_.begin(b), r1 = part_.end(b);
    const Index i0 = static_cast<Index>(r0), rows = static_cast<Index>(r1 - r0);
    dgam[b].setZero(d);
    dbet[b].setZero(d);
    blk.dV.setZero(words, d);
    blk.dKq.setZero(words, d);
    blk.dKqp.setZero(words, d);
    blk.dc.setZero(words);
    if (rows == 0) return;
    LayerNormBackward(params + l.ln_gamma, it.ln, r0, r1, dg, &dH_, dgam[b].data(), dbet[b].data());
    auto dH = dH_.middleRows(i0, rows);
    auto B = B_all.middleRows(i0, rows);
    dG->middleRows(i0, rows) += dH;
    blk.dV.noalias() = B.transpose() * dH;
    blk.dB.Resize(rows, words);
    blk.dS.Resize(rows, words);
    MatMap<T> dB = blk.dB.map(), dS = blk.dS.map();
    dB.noalias() = dH * it.V.transpose();
    // Softmax over words: dS = B (dB - sum(B dB)), then the 1 / sqrt(d) scale.
    for (Index i = 0; i < rows; ++i) {
      const T dot = B.row(i).dot(dB.row(i));
      dS.row(i) = (B.row(i).array() * (dB.row(i).array() - dot) * scale).matrix();
    }
    dG->middleRows(i0, rows).noalias() += dS * it.Kq;
    dP->middleRows(i0, rows).noalias() += dS * it.Kqp;
    blk.dKq.noalias() = dS.transpose() * G.middleRows(i0, rows);
    blk.dKqp.noalias() = dS.transpose() * P.middleRows(i0, rows);
    blk.dc = dS.colwise().sum();
  });
  Mat<T> dKq = Mat<T>::Zero(words, d), dKqp = Mat<T>::Zero(words, d), dV = Mat<T>::Zero(words, d);
  RowVec<T> dc = RowVec<T>::Zero(words);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    const Block& blk = blocks_[b];
    dKq += blk.dKq;
    dKqp += blk.dKqp;
    dV += blk.dV;
    dc += blk.dc;
    RowVecMap<T>(dgamma, d) += dgam[b];
    RowVecMap<T>(dbeta, d) += dbet[b];
  }

  // Keys and values (L x d algebra).
  ConstRowVecMap<T> bq(params + l.q.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  Mat<T> dK = dKq * wq;
  dK.noalias() += dKqp * wqp;
  dK.noalias() += dc.transpose() * bq;
  MatMap<T>(grads + l.q.w, d, d).noalias() += dKq.transpose() * it.K;
  MatMap<T>(grads + l.qp.w, d, d).noalias() += dKqp.transpose() * it.K;
  RowVecMap<T>(grads + l.q.b, d).noalias() += dc * it.K;
  dE->noalias() += dK * wk.transpose();
  MatMap<T>(grads + l.k.w, d, d).noalias() += it.E.transpose() * dK;
  RowVecMap<T>(grads + l.k.b, d) += dK.colwise().sum();
  MatMap<T>(grads + l.kp.w, d, d).noalias() += it.AP.transpose() * dK;
  RowVecMap<T>(grads + l.kp.b, d) += dK.colwise().sum();
  const Mat<T> dAP = dK * wkp.transpose();
  dE->noalias() += dV * wv.transpose();
  MatMap<T>(grads + l.v.w, d, d).noalias() += it.E.transpose() * dV;
  RowVecMap<T>(grads + l.v.b, d) += dV.colwise().sum();

  // The softmax over Gaussians behind A P: dA = P dAP^T, then per word the
  // dot of A and dA over all Gaussians (summed per block, in block order).
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    const Index i0 = static_cast<Index>(part_.begin(b)), rows = static_cast<Index>(part_.size(b));
    blk.dots.setZero(words);
    if (rows == 0) return;
    auto dA = dA_all.middleRows(i0, rows);
    dA.noalias() = P.middleRows(i0, rows) * dAP.transpose();
    blk.S.Resize(rows, words);
    MatMap<T> A = blk.S.map();
    A = exp_scores.middleRows(i0, rows) * it.inv_sum.asDiagonal();  // A of the block
    dP->middleRows(i0, rows).noalias() += A * dAP;
    blk.dots = A.cwiseProduct(dA).colwise().sum();
  });
  RowVec<T> dots = RowVec<T>::Zero(words);
  for (const Block& blk : blocks_) dots += blk.dots;
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    const Index i0 = static_cast<Index>(part_.begin(b)), rows = static_cast<Index>(part_.size(b));
    blk.dE.setZero(words, d);
    if (rows == 0) return;
    // blk.S still holds this block's A.
    const MatMap<T> A = blk.S.map();
    blk.dS.Resize(rows, words);
    MatMap<T> dSg = blk.dS.map();
    dSg = A.cwiseProduct(dA_all.middleRows(i0, rows).rowwise() - dots);  // dL/d(E G^T), N x L
    dG->middleRows(i0, rows).noalias() += dSg * it.E;
    blk.dE.noalias() = dSg.transpose() * G.middleRows(i0, rows);
  });
  for (const Block& blk : blocks_) *dE += blk.dE;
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

template class FieldModel<float>;
template class FieldModel<double>;

}  // namespace carf::refer
