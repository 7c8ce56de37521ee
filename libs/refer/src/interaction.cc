// The position-aware cross-attention phi of the referring field (design
// notes §6) and its backward:
//   A = softmax_N(E G^T);  K = E Wk + bk + (A P) Wkp + bkp;  V = E Wv + bv
//   S = (G Wq + P Wqp + bq) K^T / sqrt(d) = G Kq^T + P Kqp^T + c  (Kq = K Wq^T, Kqp = K Wqp^T, c = K bq)
//   g = LayerNorm(softmax_L(S) V + G)
//
// Work mapping: Gaussians are split into the model's fixed blocks (one per
// pool thread) and each block is walked in tiles of kTile rows, so that every
// per-Gaussian product (with L = a few words on one side) runs on data that
// is still in cache instead of streaming whole N x d matrices through Eigen's
// packing once per product. Sums over Gaussians are formed per block and
// added over blocks in block order (deterministic for a given block count).
#include <algorithm>
#include <cmath>
#include <limits>

#include "carf/refer/field_model.h"

namespace carf::refer {

namespace {

using Index = Eigen::Index;
constexpr Index kTile = 128;

// Calls fn(row0, rows) over the tiles of block b.
template <typename Fn>
void ForEachTile(const BlockPartition& part, int b, Fn&& fn) {
  const Index begin = static_cast<Index>(part.begin(b)), end = static_cast<Index>(part.end(b));
  for (Index r = begin; r < end; r += kTile) fn(r, std::min(kTile, end - r));
}

// out (L x d) += a^T b for a tile: a is rows x L (a few words), b rows x d.
// As rank-one updates row by row: out stays in L1 and each update is one
// contiguous d-wide multiply-add; Eigen's GEMM spends more on packing the
// tall operands than on the product at this shape.
template <typename T, typename A, typename B>
void AddTransposedProduct(const A& a, const B& b, Mat<T>* out) {
  for (Index i = 0; i < a.rows(); ++i) {
    const auto brow = b.row(i);
    for (Index l = 0; l < a.cols(); ++l) out->row(l) += a(i, l) * brow;
  }
}


}  // namespace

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
  it->g.resize(n, d);
  it->ln.xhat.resize(n, d);
  it->ln.rstd.resize(n);
  MatMap<T> exp_scores = it->exp_scores.map();
  MatMap<T> B_all = it->B.map();

  // Softmax over Gaussians of E G^T, per word: block maxima, then
  // exponentials, sums and the unnormalised A P per block.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.max.setConstant(words, -std::numeric_limits<T>::infinity());
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto s = exp_scores.middleRows(r0, rows);
      s.noalias() = G.middleRows(r0, rows).lazyProduct(E.transpose());
      blk.max = blk.max.cwiseMax(s.colwise().maxCoeff());
    });
  });
  RowVec<T> max = RowVec<T>::Constant(words, -std::numeric_limits<T>::infinity());
  for (const Block& blk : blocks_) max = max.cwiseMax(blk.max);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.sum.setZero(words);
    blk.AP.setZero(words, d);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto s = exp_scores.middleRows(r0, rows);
      s = (s.rowwise() - max).array().exp().matrix();
      AddColumnSums<T>(s, blk.sum.data());
      AddTransposedProduct<T>(s, P.middleRows(r0, rows), &blk.AP);
    });
  });
  RowVec<T> sum = RowVec<T>::Zero(words);
  it->AP.setZero(words, d);
  for (const Block& blk : blocks_) {
    sum += blk.sum;
    it->AP += blk.AP;
  }
  it->inv_sum = sum.cwiseInverse();
  it->AP = it->inv_sum.asDiagonal() * it->AP;

  // Keys, values and the query projections folded into the keys (L x d algebra).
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

  // Per tile: scores over words, softmax, values, residual, LayerNorm.
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  const T eps = static_cast<T>(l.config.layer_norm_eps);
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto B = B_all.middleRows(r0, rows);
      // Products with L (a few words) on one side: coefficient-wise dot products of
      // contiguous rows beat a blocked GEMM whose packing dominates at this shape.
      B.noalias() = G.middleRows(r0, rows).lazyProduct(it->Kq.transpose());
      B.noalias() += P.middleRows(r0, rows).lazyProduct(it->Kqp.transpose());
      B.rowwise() += it->c;
      B *= scale;
      for (Index i = 0; i < rows; ++i) {
        auto row = B.row(i);
        row = (row.array() - row.maxCoeff()).exp().matrix();
        row /= row.sum();
      }
      Mat<T>& H = blk.H;
      H.noalias() = B * it->V;
      H += G.middleRows(r0, rows);
      for (Index i = 0; i < rows; ++i) {
        const T mean = H.row(i).mean();
        const T var = (H.row(i).array() - mean).square().mean();
        const T rstd = T(1) / std::sqrt(var + eps);
        it->ln.rstd[r0 + i] = rstd;
        it->ln.xhat.row(r0 + i) = (H.row(i).array() - mean) * rstd;
        it->g.row(r0 + i) = it->ln.xhat.row(r0 + i).cwiseProduct(gamma) + beta;
      }
    });
  });
}

template <typename T>
void FieldModel<T>::InteractionBackward(const T* params, const GaussianTape<T>& gt, const InteractionTape<T>& it,
                                        const OutputGrad& og, Mat<T>* dG, Mat<T>* dP, Mat<T>* dE, T* grads) {
  const FieldLayout& l = *layout_;
  const Index n = static_cast<Index>(l.num_gaussians);
  const Index d = l.config.dim;
  const Index words = it.E.rows();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  const ConstMatMap<T> B_all = it.B.map();
  const ConstMatMap<T> exp_scores = it.exp_scores.map();
  dA_.Resize(n, words);
  MatMap<T> dA_all = dA_.map();
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d);

  // Per tile: dL/dg, LayerNorm, residual, values and the softmax over words.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.dgamma.setZero(d);
    blk.dbeta.setZero(d);
    blk.dV.setZero(words, d);
    blk.dKq.setZero(words, d);
    blk.dKqp.setZero(words, d);
    blk.dc.setZero(words);
    auto extra = std::lower_bound(og.extra.begin(), og.extra.end(), part_.begin(b));
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      Mat<T>& dy = blk.dy;
      dy.noalias() = og.dm->segment(r0, rows) * og.ebar;
      for (; extra != og.extra.end() && static_cast<Index>(*extra) < r0 + rows; ++extra) {
        dy.row(static_cast<Index>(*extra) - r0) += og.share;
      }
      // LayerNorm: dH = (dxhat - mean(dxhat) - xhat mean(dxhat xhat)) rstd, dxhat = dy gamma.
      const auto xhat = it.ln.xhat.middleRows(r0, rows);
      for (Index i = 0; i < rows; ++i) {
        blk.dgamma += dy.row(i).cwiseProduct(xhat.row(i));
        blk.dbeta += dy.row(i);
      }
      Mat<T>& dH = blk.dH;
      dH = dy.array().rowwise() * gamma.array();
      for (Index i = 0; i < rows; ++i) {
        const T mean_d = dH.row(i).mean();
        const T mean_dx = dH.row(i).dot(xhat.row(i)) / static_cast<T>(d);
        dH.row(i) = (dH.row(i).array() - mean_d - xhat.row(i).array() * mean_dx) * it.ln.rstd[r0 + i];
      }
      const auto B = B_all.middleRows(r0, rows);
      dG->middleRows(r0, rows) += dH;
      AddTransposedProduct<T>(B, dH, &blk.dV);
      blk.dB.noalias() = dH.lazyProduct(it.V.transpose());
      // Softmax over words: dS = B (dB - sum(B dB)), then the 1 / sqrt(d) scale.
      Mat<T>& dS = blk.dS;
      dS.resize(rows, words);
      for (Index i = 0; i < rows; ++i) {
        const T dot = B.row(i).dot(blk.dB.row(i));
        dS.row(i) = (B.row(i).array() * (blk.dB.row(i).array() - dot) * scale).matrix();
      }
      dG->middleRows(r0, rows).noalias() += dS * it.Kq;
      dP->middleRows(r0, rows).noalias() += dS * it.Kqp;
      AddTransposedProduct<T>(dS, G.middleRows(r0, rows), &blk.dKq);
      AddTransposedProduct<T>(dS, P.middleRows(r0, rows), &blk.dKqp);
      AddColumnSums<T>(dS, blk.dc.data());
    });
  });
  Mat<T> dKq = Mat<T>::Zero(words, d), dKqp = Mat<T>::Zero(words, d), dV = Mat<T>::Zero(words, d);
  RowVec<T> dc = RowVec<T>::Zero(words);
  RowVecMap<T> dgamma(grads + l.ln_gamma, d), dbeta(grads + l.ln_beta, d);
  for (const Block& blk : blocks_) {
    dKq += blk.dKq;
    dKqp += blk.dKqp;
    dV += blk.dV;
    dc += blk.dc;
    dgamma += blk.dgamma;
    dbeta += blk.dbeta;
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
    blk.dots.setZero(words);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto dA = dA_all.middleRows(r0, rows);
      dA.noalias() = P.middleRows(r0, rows).lazyProduct(dAP.transpose());
      blk.A = exp_scores.middleRows(r0, rows) * it.inv_sum.asDiagonal();
      dP->middleRows(r0, rows).noalias() += blk.A * dAP;
      AddColumnSums<T>(blk.A.cwiseProduct(dA), blk.dots.data());
    });
  });
  RowVec<T> dots = RowVec<T>::Zero(words);
  for (const Block& blk : blocks_) dots += blk.dots;
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.dE.setZero(words, d);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      blk.A = exp_scores.middleRows(r0, rows) * it.inv_sum.asDiagonal();
      blk.dS = blk.A.cwiseProduct(dA_all.middleRows(r0, rows).rowwise() - dots);  // dL/d(E G^T)
      dG->middleRows(r0, rows).noalias() += blk.dS * it.E;
      AddTransposedProduct<T>(blk.dS, G.middleRows(r0, rows), &blk.dE);
    });
  });
  for (const Block& blk : blocks_) *dE += blk.dE;
}

#define CARF_INSTANTIATE(T)                                                                                  \
  template void FieldModel<T>::InteractionForward(const T*, const GaussianTape<T>&, const Mat<T>&,            \
                                                  InteractionTape<T>*);                                       \
  template void FieldModel<T>::InteractionBackward(const T*, const GaussianTape<T>&, const InteractionTape<T>&, \
                                                   const OutputGrad&, Mat<T>*, Mat<T>*, Mat<T>*, T*);
CARF_INSTANTIATE(float)
CARF_INSTANTIATE(double)
#undef CARF_INSTANTIATE

}  // namespace carf::refer
