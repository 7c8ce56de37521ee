// The position-aware cross-attention phi of the referring field (design
// notes §6) and its backward:
//   A = softmax_N(E G^T);  K = E Wk + bk + (A P) Wkp + bkp;  V = E Wv + bv
//   S = (G Wq + P Wqp + bq) K^T / sqrt(d) = G Kq^T + P Kqp^T + c  (Kq = K Wq^T, Kqp = K Wqp^T, c = K bq)
//   g = LayerNorm(softmax_L(S) V + G)
//
// Work mapping. All passes of a step (its queries, and their views with
// --cam-fusion lang) run together: their words are stacked (W rows in all),
// and everything that is row-wise in the words - the softmax over Gaussians,
// A P, K, V, the scores S before each pass's own softmax over its words, and
// all their gradients - is one product over the stack. Gaussians are split
// into the model's fixed blocks (one per pool thread) and each block is
// walked in tiles of kTile rows, so every phase reads G and P (and adds into
// dG, dP) once per step, with the tile in cache while each product with the
// stack runs as one GEMM. Only what is genuinely per pass - H = B V + G, its
// LayerNorm and g - is done pass by pass on the tile, and recomputed from the
// kept B and rstd rather than stored. Sums over Gaussians are formed per
// block and added over blocks in block order (deterministic for a given
// block count).
#include <algorithm>
#include <cmath>
#include <limits>

#include "carf/refer/attention_keys.h"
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

// H = B V + G of one pass on a tile, then its LayerNorm's xhat in place
// (rstd given: the forward's, kept in the tape).
template <typename T, typename BB, typename VV, typename GG>
void RecomputeXhat(const BB& B, const VV& V, const GG& Gt, const T* rstd, Mat<T>* xhat) {
  xhat->noalias() = B * V;
  *xhat += Gt;
  for (Index i = 0; i < xhat->rows(); ++i) {
    const T mean = xhat->row(i).mean();
    xhat->row(i) = (xhat->row(i).array() - mean) * rstd[i];
  }
}

}  // namespace

template <typename T>
void FieldModel<T>::InteractionForward(const T* params, const GaussianTape<T>& gt,
                                       const std::vector<InteractionTape<T>*>& passes, InteractionStack<T>* st) {
  const FieldLayout& l = *layout_;
  const Index n = static_cast<Index>(l.num_gaussians);
  const Index d = l.config.dim;
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  Index W = 0;
  for (InteractionTape<T>* t : passes) {
    t->word0 = W;
    W += t->words();
  }
  st->E.resize(W, d);
  for (InteractionTape<T>* t : passes) {
    st->E.middleRows(t->word0, t->words()) = t->E;
    t->rstd.resize(n);
    t->base.resize(n);
    t->proj.Resize(n, t->units.cols());
    t->gnorm.resize(t->units.cols() > 0 ? n : 0);
  }
  st->exp_scores.Resize(n, W);
  st->B.Resize(n, W);
  MatMap<T> exp_scores = st->exp_scores.map();

  // Softmax over Gaussians of E G^T (times the config's scale), per word:
  // block maxima, then exponentials, sums and the unnormalised A P per block.
  const T softmax_scale = static_cast<T>(l.config.gaussian_softmax_scale());
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.max.setConstant(W, -std::numeric_limits<T>::infinity());
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto s = exp_scores.middleRows(r0, rows);
      s.noalias() = G.middleRows(r0, rows) * st->E.transpose();
      if (softmax_scale != T(1)) s *= softmax_scale;
      blk.max = blk.max.cwiseMax(s.colwise().maxCoeff());
    });
  });
  RowVec<T> max = RowVec<T>::Constant(W, -std::numeric_limits<T>::infinity());
  for (const Block& blk : blocks_) max = max.cwiseMax(blk.max);
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.sum.setZero(W);
    blk.AP.setZero(W, d);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      auto s = exp_scores.middleRows(r0, rows);
      s = (s.rowwise() - max).array().exp().matrix();
      AddColumnSums<T>(s, blk.sum.data());
      blk.AP.noalias() += s.transpose() * P.middleRows(r0, rows);
    });
  });

  // Keys, values and the query projections folded into the keys (W x d algebra).
  RowVec<T> sum = RowVec<T>::Zero(W);
  st->AP.setZero(W, d);
  for (const Block& blk : blocks_) {
    sum += blk.sum;
    st->AP += blk.AP;
  }
  st->inv_sum = sum.cwiseInverse();
  st->AP = st->inv_sum.asDiagonal() * st->AP;
  KeysForward(l, params, st);

  // Per tile: the scores of every pass at once; then per pass the softmax
  // over its words, values, residual, LayerNorm, and g reduced at once to its
  // logit (and projections).
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  const T eps = static_cast<T>(l.config.layer_norm_eps);
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  MatMap<T> B_all = st->B.map();
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      auto B = B_all.middleRows(r0, rows);
      B.noalias() = Gt * st->Kq.transpose();
      B.noalias() += P.middleRows(r0, rows) * st->Kqp.transpose();
      B.rowwise() += st->c;
      B *= scale;
      for (InteractionTape<T>* t : passes) {
        auto Bp = B.middleCols(t->word0, t->words());
        for (Index i = 0; i < rows; ++i) {
          auto row = Bp.row(i);
          row = (row.array() - row.maxCoeff()).exp().matrix();
          row /= row.sum();
        }
        Mat<T>& H = blk.H;
        H.noalias() = Bp * st->V.middleRows(t->word0, t->words());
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
void FieldModel<T>::InteractionRows(const T* params, const GaussianTape<T>& gt, const InteractionStack<T>& st,
                                    const InteractionTape<T>& t, const std::vector<size_t>& rows, Mat<T>* g) const {
  const FieldLayout& l = *layout_;
  const Index d = l.config.dim;
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  const ConstMatMap<T> B = st.B.map();
  const auto V = st.V.middleRows(t.word0, t.words());
  g->resize(static_cast<Index>(rows.size()), d);
  RowVec<T> h(d);
  for (size_t k = 0; k < rows.size(); ++k) {
    const Index r = static_cast<Index>(rows[k]);
    h.noalias() = B.row(r).segment(t.word0, t.words()) * V;
    h += gt.G().row(r);
    const T mean = h.mean();
    g->row(static_cast<Index>(k)) = ((h.array() - mean) * t.rstd[r]).matrix().cwiseProduct(gamma) + beta;
  }
}

template <typename T>
void FieldModel<T>::InteractionBackward(const T* params, const GaussianTape<T>& gt, const InteractionStack<T>& st,
                                        std::vector<InteractionGrad<T>>& passes, Mat<T>* dG, Mat<T>* dP, T* grads) {
  const FieldLayout& l = *layout_;
  const Index d = l.config.dim;
  const Index W = st.words();
  const size_t np = passes.size();
  const Mat<T>& G = gt.G();
  const Mat<T>& P = gt.P;
  const T scale = T(1) / std::sqrt(static_cast<T>(d));
  ConstRowVecMap<T> gamma(params + l.ln_gamma, d), beta(params + l.ln_beta, d);
  const ConstMatMap<T> B_all = st.B.map();

  // Per tile and pass: g's LayerNorm recomputed, dL/dg, LayerNorm, residual,
  // values and the softmax over words, into the tile's dS over the stack;
  // then the products with the stack once per tile.
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.dgamma.setZero(d);
    blk.dbeta.setZero(d);
    blk.dV.setZero(W, d);
    blk.dKq.setZero(W, d);
    blk.dKqp.setZero(W, d);
    blk.dc.setZero(W);
    blk.debar.assign(np, RowVec<T>::Zero(d));  // here sum_i dm_i xhat_i; finished below
    blk.dm_sum.assign(np, T(0));
    std::vector<typename std::vector<size_t>::const_iterator> extra(np);
    for (size_t p = 0; p < np; ++p) {
      extra[p] = std::lower_bound(passes[p].extra.begin(), passes[p].extra.end(), part_.begin(b));
    }
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      const auto Pt = P.middleRows(r0, rows);
      auto dGt = dG->middleRows(r0, rows);
      Mat<T>& dS = blk.dS;
      dS.resize(rows, W);
      for (size_t p = 0; p < np; ++p) {
        const InteractionGrad<T>& pg = passes[p];
        const InteractionTape<T>& t = *pg.tape;
        const auto B = B_all.middleRows(r0, rows).middleCols(t.word0, t.words());
        const auto V = st.V.middleRows(t.word0, t.words());
        const auto dm = pg.dm->segment(r0, rows);
        auto dSp = dS.middleCols(t.word0, t.words());
        // Only the rows with a gradient - a weight in one of the pass's views
        // (dm != 0; about a third of the Gaussians per query on the sample) or
        // pooled by the contrastive loss - have work below: gathered, so the
        // pass's products run over them alone (the others' dS is zero).
        std::vector<Index>& active = blk.active;
        std::vector<char>& pooled = blk.pooled;
        active.clear();
        pooled.clear();
        for (Index i = 0; i < rows; ++i) {
          const bool in_pool = extra[p] != pg.extra.end() && static_cast<Index>(*extra[p]) == r0 + i;
          if (in_pool) ++extra[p];
          if (dm[i] != T(0) || in_pool) {
            active.push_back(i);
            pooled.push_back(in_pool);
          }
        }
        dSp.setZero();
        const Index a = static_cast<Index>(active.size());
        if (a == 0) continue;
        Mat<T>& Bc = blk.Bc;
        Mat<T>& Gc = blk.Gc;
        Bc.resize(a, t.words());
        Gc.resize(a, d);
        blk.dmc.resize(a);
        blk.rstdc.resize(static_cast<size_t>(a));
        for (Index k = 0; k < a; ++k) {
          const Index i = active[static_cast<size_t>(k)];
          Bc.row(k) = B.row(i);
          Gc.row(k) = Gt.row(i);
          blk.dmc[k] = dm[i];
          blk.rstdc[static_cast<size_t>(k)] = t.rstd[r0 + i];
        }
        Mat<T>& xhat = blk.xhat;
        RecomputeXhat<T>(Bc, V, Gc, blk.rstdc.data(), &xhat);
        // debar = sum_i dm_i g_i = gamma * (sum_i dm_i xhat_i) + beta * sum_i dm_i.
        blk.debar[p].noalias() += blk.dmc.transpose() * xhat;
        blk.dm_sum[p] += blk.dmc.sum();
        Mat<T>& dy = blk.dy;
        dy.noalias() = blk.dmc * t.ebar;
        for (Index k = 0; k < a; ++k) {
          if (pooled[static_cast<size_t>(k)]) dy.row(k) += pg.share;
        }
        // LayerNorm: dH = (dxhat - mean(dxhat) - xhat mean(dxhat xhat)) rstd, dxhat = dy gamma.
        for (Index k = 0; k < a; ++k) {
          blk.dgamma += dy.row(k).cwiseProduct(xhat.row(k));
          blk.dbeta += dy.row(k);
        }
        Mat<T>& dH = blk.dH;
        dH = dy.array().rowwise() * gamma.array();
        for (Index k = 0; k < a; ++k) {
          const T mean_d = dH.row(k).mean();
          const T mean_dx = dH.row(k).dot(xhat.row(k)) / static_cast<T>(d);
          dH.row(k) = (dH.row(k).array() - mean_d - xhat.row(k).array() * mean_dx) * blk.rstdc[static_cast<size_t>(k)];
        }
        for (Index k = 0; k < a; ++k) dGt.row(active[static_cast<size_t>(k)]) += dH.row(k);
        blk.dV.middleRows(t.word0, t.words()).noalias() += Bc.transpose() * dH;
        blk.dB.noalias() = dH * V.transpose();
        // Softmax over the pass's words: dS = B (dB - sum(B dB)), then the 1 / sqrt(d) scale.
        for (Index k = 0; k < a; ++k) {
          const T dot = Bc.row(k).dot(blk.dB.row(k));
          dSp.row(active[static_cast<size_t>(k)]) = (Bc.row(k).array() * (blk.dB.row(k).array() - dot) * scale).matrix();
        }
      }
      dGt.noalias() += dS * st.Kq;
      dP->middleRows(r0, rows).noalias() += dS * st.Kqp;
      blk.dKq.noalias() += dS.transpose() * Gt;
      blk.dKqp.noalias() += dS.transpose() * Pt;
      AddColumnSums<T>(dS, blk.dc.data());
    });
    for (size_t p = 0; p < np; ++p) blk.debar[p] = blk.debar[p].cwiseProduct(gamma) + blk.dm_sum[p] * beta;
  });
  RowVecMap<T> dgamma(grads + l.ln_gamma, d), dbeta(grads + l.ln_beta, d);
  Mat<T> dKq = Mat<T>::Zero(W, d), dKqp = Mat<T>::Zero(W, d), dV = Mat<T>::Zero(W, d);
  RowVec<T> dc = RowVec<T>::Zero(W);
  for (size_t p = 0; p < np; ++p) passes[p].debar.setZero(d);
  for (const Block& blk : blocks_) {
    dgamma += blk.dgamma;
    dbeta += blk.dbeta;
    dKq += blk.dKq;
    dKqp += blk.dKqp;
    dV += blk.dV;
    dc += blk.dc;
    for (size_t p = 0; p < np; ++p) passes[p].debar += blk.debar[p];
  }

  // Keys and values (W x d algebra).
  KeysGrad<T> kg;
  KeysBackward(l, params, st, dKq, dKqp, dc, dV, grads, &kg);
  Mat<T>& dE = kg.dE;
  const Mat<T>& dAP = kg.dAP;
  const RowVec<T>& dots = kg.dots;

  const T softmax_scale = static_cast<T>(l.config.gaussian_softmax_scale());
  // The softmax over Gaussians behind A P, per tile over the stack:
  // dA = P dAP^T, dP += A dAP, dS = A (dA - dots) = dL/d(E G^T).
  const ConstMatMap<T> exp_scores = st.exp_scores.map();
  ForEachBlock(part_, [&](int b) {
    Block& blk = blocks_[static_cast<size_t>(b)];
    blk.dE.setZero(W, d);
    ForEachTile(part_, b, [&](Index r0, Index rows) {
      const auto Gt = G.middleRows(r0, rows);
      const auto Pt = P.middleRows(r0, rows);
      blk.dA.noalias() = Pt * dAP.transpose();
      blk.A = exp_scores.middleRows(r0, rows) * st.inv_sum.asDiagonal();
      dP->middleRows(r0, rows).noalias() += blk.A * dAP;
      blk.dS = blk.A.cwiseProduct(blk.dA.rowwise() - dots);
      if (softmax_scale != T(1)) blk.dS *= softmax_scale;  // dL/d(E G^T), through the scale
      dG->middleRows(r0, rows).noalias() += blk.dS * st.E;
      blk.dE.noalias() += blk.dS.transpose() * Gt;
    });
  });
  for (const Block& blk : blocks_) dE += blk.dE;
  for (size_t p = 0; p < np; ++p) *passes[p].dE += dE.middleRows(passes[p].tape->word0, passes[p].tape->words());
}

#define CARF_INSTANTIATE(T)                                                                                    \
  template void FieldModel<T>::InteractionForward(const T*, const GaussianTape<T>&,                             \
                                                  const std::vector<InteractionTape<T>*>&, InteractionStack<T>*); \
  template void FieldModel<T>::InteractionRows(const T*, const GaussianTape<T>&, const InteractionStack<T>&,     \
                                               const InteractionTape<T>&, const std::vector<size_t>&, Mat<T>*)   \
      const;                                                                                                     \
  template void FieldModel<T>::InteractionBackward(const T*, const GaussianTape<T>&, const InteractionStack<T>&, \
                                                   std::vector<InteractionGrad<T>>&, Mat<T>*, Mat<T>*, T*);
CARF_INSTANTIATE(float)
CARF_INSTANTIATE(double)
#undef CARF_INSTANTIATE

}  // namespace carf::refer
