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
// packing once per product. All passes of a step (its queries, and their
// views with --cam-fusion lang) run inside the same tile loop, so each phase
// reads G, P (and adds into dG, dP) once for the whole step; g, H and the
// LayerNorm's xhat are recomputed per tile from the kept B and rstd instead
// of being stored, which keeps the forward's memory at N x L per pass. Sums
// over Gaussians are formed per block and added over blocks in block order
// (deterministic for a given block count).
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
void FieldModel<T>::InteractionForward(const T* params, const GaussianTape<T>& gt,
                                       const std::vector<InteractionTape<T>*>& passes) {
  const FieldLayout& l = *layout_;
  const Index n = static_cast<Index>(l.num_gaussians);
  const Index d = l.config.dim;
  const size_t np = passes.size();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  for (InteractionTape<T>* t : passes) {
    const Index words = t->E.rows();
    t->ebar = t->E.colwise().sum();
    t->exp_scores.Resize(n, words);
    t->B.Resize(n, words);
    t->rstd.resize(n);
    t->base.resize(n);
    t->proj.Resize(n, t->units.cols());
    t->gnorm.resize(t->units.cols() > 0 ? n : 0);
  }
  for (Block& blk : blocks_) {
    if (blk.pass.size() < np) blk.pass.resize(np);
  }

  // Softmax over Gaussians of E G^T, per word: block maxima, then
  // exponentials, sums and the unnormalised A P per block.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    for (size_t p = 0; p < np; ++p) {
      blk.pass[p].max.setConstant(passes[p]->E.rows(), -std::numeric_limits<T>::infinity());
    }
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      for (size_t p = 0; p < np; ++p) {
        auto s = passes[p]->exp_scores.map().middleRows(r0, rows);
        s.noalias() = Gt.lazyProduct(passes[p]->E.transpose());
        blk.pass[p].max = blk.pass[p].max.cwiseMax(s.colwise().maxCoeff());
      }
    });
  });
  std::vector<RowVec<T>> max(np);
  for (size_t p = 0; p < np; ++p) {
    max[p] = RowVec<T>::Constant(passes[p]->E.rows(), -std::numeric_limits<T>::infinity());
    for (const Block& blk : blocks_) max[p] = max[p].cwiseMax(blk.pass[p].max);
  }
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    for (size_t p = 0; p < np; ++p) {
      blk.pass[p].sum.setZero(passes[p]->E.rows());
      blk.pass[p].AP.setZero(passes[p]->E.rows(), d);
    }
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Pt = P.middleRows(r0, rows);
      for (size_t p = 0; p < np; ++p) {
        auto s = passes[p]->exp_scores.map().middleRows(r0, rows);
        s = (s.rowwise() - max[p]).array().exp().matrix();
        AddColumnSums<T>(s, blk.pass[p].sum.data());
        AddTransposedProduct<T>(s, Pt, &blk.pass[p].AP);
      }
    });
  });

  // Keys, values and the query projections folded into the keys (L x d algebra).
  ConstRowVecMap<T> bq(params + l.q.b, d), bk(params + l.k.b, d), bkp(params + l.kp.b, d), bv(params + l.v.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  for (size_t p = 0; p < np; ++p) {
    InteractionTape<T>* t = passes[p];
    const Index words = t->E.rows();
    RowVec<T> sum = RowVec<T>::Zero(words);
    t->AP.setZero(words, d);
    for (const Block& blk : blocks_) {
      sum += blk.pass[p].sum;
      t->AP += blk.pass[p].AP;
    }
    t->inv_sum = sum.cwiseInverse();
    t->AP = t->inv_sum.asDiagonal() * t->AP;
    t->K.noalias() = t->E * wk;
    t->K.noalias() += t->AP * wkp;
    t->K.rowwise() += bk + bkp;
    t->V.noalias() = t->E * wv;
    t->V.rowwise() += bv;
    t->Kq.noalias() = t->K * wq.transpose();
    t->Kqp.noalias() = t->K * wqp.transpose();
    t->c.noalias() = (t->K * bq.transpose()).transpose();
  }

  // Per tile and pass: scores over words, softmax, values, residual,
  // LayerNorm, and g reduced at once to its logit (and projections).
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  const T eps = static_cast<T>(l.config.layer_norm_eps);
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      const auto Pt = P.middleRows(r0, rows);
      for (size_t p = 0; p < np; ++p) {
        InteractionTape<T>* t = passes[p];
        auto B = t->B.map().middleRows(r0, rows);
        // Products with L (a few words) on one side: coefficient-wise dot products of
        // contiguous rows beat a blocked GEMM whose packing dominates at this shape.
        B.noalias() = Gt.lazyProduct(t->Kq.transpose());
        B.noalias() += Pt.lazyProduct(t->Kqp.transpose());
        B.rowwise() += t->c;
        B *= scale;
        for (Index i = 0; i < rows; ++i) {
          auto row = B.row(i);
          row = (row.array() - row.maxCoeff()).exp().matrix();
          row /= row.sum();
        }
        Mat<T>& H = blk.H;
        H.noalias() = B * t->V;
        H += Gt;
        for (Index i = 0; i < rows; ++i) {
          const T mean = H.row(i).mean();
          const T var = (H.row(i).array() - mean).square().mean();
          const T rstd = T(1) / std::sqrt(var + eps);
          t->rstd[r0 + i] = rstd;
          H.row(i) = ((H.row(i).array() - mean) * rstd).matrix().cwiseProduct(gamma) + beta;  // now g
        }
        t->base.segment(r0, rows).noalias() = H * t->ebar.transpose();
        if (t->units.cols() > 0) {
          t->proj.map().middleRows(r0, rows).noalias() = H * t->units;
          t->gnorm.segment(r0, rows) = H.rowwise().norm();
        }
      }
    });
  });
}

template <typename T>
void FieldModel<T>::InteractionRows(const T* params, const GaussianTape<T>& gt, const InteractionTape<T>& t,
                                    const std::vector<size_t>& rows, Mat<T>* g) const {
  const FieldLayout& l = *layout_;
  const Index d = l.config.dim;
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  const ConstMatMap<T> B = t.B.map();
  g->resize(static_cast<Index>(rows.size()), d);
  RowVec<T> h(d);
  for (size_t k = 0; k < rows.size(); ++k) {
    const Index r = static_cast<Index>(rows[k]);
    h.noalias() = B.row(r) * t.V;
    h += gt.G().row(r);
    const T mean = h.mean();
    g->row(static_cast<Index>(k)) = ((h.array() - mean) * t.rstd[r]).matrix().cwiseProduct(gamma) + beta;
  }
}

template <typename T>
void FieldModel<T>::InteractionBackward(const T* params, const GaussianTape<T>& gt,
                                        std::vector<InteractionGrad<T>>& passes, Mat<T>* dG, Mat<T>* dP, T* grads) {
  const FieldLayout& l = *layout_;
  const Index d = l.config.dim;
  const size_t np = passes.size();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  for (Block& blk : blocks_) {
    if (blk.pass.size() < np) blk.pass.resize(np);
  }

  // Per tile and pass: g's LayerNorm recomputed, dL/dg, LayerNorm, residual,
  // values and the softmax over words; dG and dP rows stay in cache over the passes.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.dgamma.setZero(d);
    blk.dbeta.setZero(d);
    std::vector<typename std::vector<size_t>::const_iterator> extra(np);
    for (size_t p = 0; p < np; ++p) {
      const Index words = passes[p].tape->E.rows();
      PassSums& ps = blk.pass[p];
      ps.dV.setZero(words, d);
      ps.dKq.setZero(words, d);
      ps.dKqp.setZero(words, d);
      ps.dc.setZero(words);
      ps.debar.setZero(d);  // here: sum_i dm_i xhat_i, and sum_i dm_i in dc's place below
      extra[p] = std::lower_bound(passes[p].extra.begin(), passes[p].extra.end(), part_.begin(b));
    }
    std::vector<T> dm_sum(np, T(0));
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      const auto Pt = P.middleRows(r0, rows);
      auto dGt = dG->middleRows(r0, rows);
      auto dPt = dP->middleRows(r0, rows);
      for (size_t p = 0; p < np; ++p) {
        const InteractionGrad<T>& pg = passes[p];
        const InteractionTape<T>& t = *pg.tape;
        PassSums& ps = blk.pass[p];
        const auto B = t.B.map().middleRows(r0, rows);
        const auto dm = pg.dm->segment(r0, rows);
        // xhat of H = B V + G, from the kept rstd.
        Mat<T>& xhat = blk.xhat;
        xhat.noalias() = B * t.V;
        xhat += Gt;
        for (Index i = 0; i < rows; ++i) {
          const T mean = xhat.row(i).mean();
          xhat.row(i) = (xhat.row(i).array() - mean) * t.rstd[r0 + i];
        }
        // debar = sum_i dm_i g_i = gamma * (sum_i dm_i xhat_i) + beta * sum_i dm_i.
        ps.debar.noalias() += dm.transpose() * xhat;
        dm_sum[p] += dm.sum();
        Mat<T>& dy = blk.dy;
        dy.noalias() = dm * t.ebar;
        for (; extra[p] != pg.extra.end() && static_cast<Index>(*extra[p]) < r0 + rows; ++extra[p]) {
          dy.row(static_cast<Index>(*extra[p]) - r0) += pg.share;
        }
        // LayerNorm: dH = (dxhat - mean(dxhat) - xhat mean(dxhat xhat)) rstd, dxhat = dy gamma.
        for (Index i = 0; i < rows; ++i) {
          blk.dgamma += dy.row(i).cwiseProduct(xhat.row(i));
          blk.dbeta += dy.row(i);
        }
        Mat<T>& dH = blk.dH;
        dH = dy.array().rowwise() * gamma.array();
        for (Index i = 0; i < rows; ++i) {
          const T mean_d = dH.row(i).mean();
          const T mean_dx = dH.row(i).dot(xhat.row(i)) / static_cast<T>(d);
          dH.row(i) = (dH.row(i).array() - mean_d - xhat.row(i).array() * mean_dx) * t.rstd[r0 + i];
        }
        dGt += dH;
        AddTransposedProduct<T>(B, dH, &ps.dV);
        blk.dB.noalias() = dH.lazyProduct(t.V.transpose());
        // Softmax over words: dS = B (dB - sum(B dB)), then the 1 / sqrt(d) scale.
        Mat<T>& dS = blk.dS;
        dS.resize(rows, t.E.rows());
        for (Index i = 0; i < rows; ++i) {
          const T dot = B.row(i).dot(blk.dB.row(i));
          dS.row(i) = (B.row(i).array() * (blk.dB.row(i).array() - dot) * scale).matrix();
        }
        dGt.noalias() += dS * t.Kq;
        dPt.noalias() += dS * t.Kqp;
        AddTransposedProduct<T>(dS, Gt, &ps.dKq);
        AddTransposedProduct<T>(dS, Pt, &ps.dKqp);
        AddColumnSums<T>(dS, ps.dc.data());
      }
    });
    for (size_t p = 0; p < np; ++p) {
      blk.pass[p].debar = blk.pass[p].debar.cwiseProduct(gamma) + dm_sum[p] * beta;
    }
  });
  RowVecMap<T> dgamma(grads + l.ln_gamma, d), dbeta(grads + l.ln_beta, d);
  for (const Block& blk : blocks_) {
    dgamma += blk.dgamma;
    dbeta += blk.dbeta;
  }

  // Keys and values (L x d algebra), per pass.
  ConstRowVecMap<T> bq(params + l.q.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  std::vector<Mat<T>> dAP(np);
  std::vector<RowVec<T>> dots(np);
  for (size_t p = 0; p < np; ++p) {
    InteractionGrad<T>& pg = passes[p];
    const InteractionTape<T>& t = *pg.tape;
    const Index words = t.E.rows();
    Mat<T> dKq = Mat<T>::Zero(words, d), dKqp = Mat<T>::Zero(words, d), dV = Mat<T>::Zero(words, d);
    RowVec<T> dc = RowVec<T>::Zero(words);
    pg.debar.setZero(d);
    for (const Block& blk : blocks_) {
      const PassSums& ps = blk.pass[p];
      dKq += ps.dKq;
      dKqp += ps.dKqp;
      dV += ps.dV;
      dc += ps.dc;
      pg.debar += ps.debar;
    }
    Mat<T>& dE = *pg.dE;
    Mat<T> dK = dKq * wq;
    dK.noalias() += dKqp * wqp;
    dK.noalias() += dc.transpose() * bq;
    MatMap<T>(grads + l.q.w, d, d).noalias() += dKq.transpose() * t.K;
    MatMap<T>(grads + l.qp.w, d, d).noalias() += dKqp.transpose() * t.K;
    RowVecMap<T>(grads + l.q.b, d).noalias() += dc * t.K;
    dE.noalias() += dK * wk.transpose();
    MatMap<T>(grads + l.k.w, d, d).noalias() += t.E.transpose() * dK;
    RowVecMap<T>(grads + l.k.b, d) += dK.colwise().sum();
    MatMap<T>(grads + l.kp.w, d, d).noalias() += t.AP.transpose() * dK;
    RowVecMap<T>(grads + l.kp.b, d) += dK.colwise().sum();
    dAP[p] = dK * wkp.transpose();
    dE.noalias() += dV * wv.transpose();
    MatMap<T>(grads + l.v.w, d, d).noalias() += t.E.transpose() * dV;
    RowVecMap<T>(grads + l.v.b, d) += dV.colwise().sum();
    // The softmax over Gaussians' sum over i of A_il dA_il with dA = P dAP^T
    // is AP_l . dAP_l: no pass over the Gaussians needed for it.
    dots[p] = t.AP.cwiseProduct(dAP[p]).rowwise().sum().transpose();
  }

  // The softmax over Gaussians behind A P, per tile and pass: dA = P dAP^T,
  // dP += A dAP, dS = A (dA - dots) = dL/d(E G^T).
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    for (size_t p = 0; p < np; ++p) blk.pass[p].dE.setZero(passes[p].tape->E.rows(), d);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      const auto Pt = P.middleRows(r0, rows);
      auto dGt = dG->middleRows(r0, rows);
      auto dPt = dP->middleRows(r0, rows);
      for (size_t p = 0; p < np; ++p) {
        const InteractionTape<T>& t = *passes[p].tape;
        blk.dA.noalias() = Pt.lazyProduct(dAP[p].transpose());
        blk.A = t.exp_scores.map().middleRows(r0, rows) * t.inv_sum.asDiagonal();
        dPt.noalias() += blk.A * dAP[p];
        blk.dS = blk.A.cwiseProduct(blk.dA.rowwise() - dots[p]);
        dGt.noalias() += blk.dS * t.E;
        AddTransposedProduct<T>(blk.dS, Gt, &blk.pass[p].dE);
      }
    });
  });
  for (size_t p = 0; p < np; ++p) {
    for (const Block& blk : blocks_) *passes[p].dE += blk.pass[p].dE;
  }
}

#define CARF_INSTANTIATE(T)                                                                                  \
  template void FieldModel<T>::InteractionForward(const T*, const GaussianTape<T>&,                           \
                                                  const std::vector<InteractionTape<T>*>&);                   \
  template void FieldModel<T>::InteractionRows(const T*, const GaussianTape<T>&, const InteractionTape<T>&,    \
                                               const std::vector<size_t>&, Mat<T>*) const;                    \
  template void FieldModel<T>::InteractionBackward(const T*, const GaussianTape<T>&,                          \
                                                   std::vector<InteractionGrad<T>>&, Mat<T>*, Mat<T>*, T*);
CARF_INSTANTIATE(float)
CARF_INSTANTIATE(double)
#undef CARF_INSTANTIATE

}  // namespace carf::refer
