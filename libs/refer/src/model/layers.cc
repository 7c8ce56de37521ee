#include "carf/refer/layers.h"

#include <cmath>

namespace carf::refer {

template <typename T>
void MlpTape<T>::Resize(const MlpSlots& mlp, size_t rows) {
  outs.resize(mlp.size());
  for (size_t k = 0; k < mlp.size(); ++k) outs[k].resize(static_cast<Eigen::Index>(rows), mlp[k].out);
}

template <typename T>
void MlpForward(const MlpSlots& mlp, const T* params, const Mat<T>& x, size_t r0, size_t r1, MlpTape<T>* tape) {
  const Eigen::Index n = static_cast<Eigen::Index>(r1 - r0);
  if (n == 0) return;
  for (size_t k = 0; k < mlp.size(); ++k) {
    const LinearSlot& s = mlp[k];
    ConstMatMap<T> w(params + s.w, s.in, s.out);
    auto out = tape->outs[k].middleRows(static_cast<Eigen::Index>(r0), n);
    if (k == 0) {
      out.noalias() = x.middleRows(static_cast<Eigen::Index>(r0), n) * w;
    } else {
      out.noalias() = tape->outs[k - 1].middleRows(static_cast<Eigen::Index>(r0), n) * w;
    }
    if (s.has_bias) out.rowwise() += ConstRowVecMap<T>(params + s.b, s.out);
    if (k + 1 < mlp.size()) out = out.cwiseMax(T(0));
  }
}

template <typename T>
void MlpBackward(const MlpSlots& mlp, const T* params, const Mat<T>& x, const MlpTape<T>& tape, size_t r0,
                 size_t r1, const Eigen::Ref<const Mat<T>>& dy, T* grads, size_t grad_base, MlpScratch<T>* scratch,
                 Mat<T>* dx) {
  const Eigen::Index n = static_cast<Eigen::Index>(r1 - r0);
  const Eigen::Index row0 = static_cast<Eigen::Index>(r0);
  if (n == 0) {
    if (dx) dx->resize(0, mlp.front().in);
    return;
  }
  // dout[k] = dL/d(output of layer k < last) for the block's rows (the last
  // layer's is dy itself); same shapes every call, so no allocation after the first.
  std::vector<Mat<T>>& dout = scratch->dout;
  if (dout.size() < mlp.size()) dout.resize(mlp.size());
  for (size_t k = 0; k + 1 < mlp.size(); ++k) dout[k].resize(n, mlp[k].out);
  auto layer = [&](size_t kk, const auto& d) {
    const LinearSlot& s = mlp[kk];
    MatMap<T> dw(grads + (s.w - grad_base), s.in, s.out);
    if (kk == 0) {
      dw.noalias() += x.middleRows(row0, n).transpose() * d;
    } else {
      dw.noalias() += tape.outs[kk - 1].middleRows(row0, n).transpose() * d;
    }
    if (s.has_bias) AddColumnSums<T>(d, grads + (s.b - grad_base));
    ConstMatMap<T> w(params + s.w, s.in, s.out);
    if (kk > 0) {
      Mat<T>& prev = dout[kk - 1];
      prev.noalias() = d * w.transpose();
      // Below the last layer the ReLU passes the gradient where the output is positive.
      prev = (tape.outs[kk - 1].middleRows(row0, n).array() > T(0)).select(prev, T(0));
    } else if (dx) {
      dx->resize(n, s.in);
      dx->noalias() = d * w.transpose();
    }
  };
  layer(mlp.size() - 1, dy);
  for (size_t kk = mlp.size() - 1; kk-- > 0;) layer(kk, dout[kk]);
}

#define CARF_INSTANTIATE(T)                                                                                  \
  template struct MlpTape<T>;                                                                                \
  template void MlpForward<T>(const MlpSlots&, const T*, const Mat<T>&, size_t, size_t, MlpTape<T>*);       \
  template void MlpBackward<T>(const MlpSlots&, const T*, const Mat<T>&, const MlpTape<T>&, size_t, size_t, \
                               const Eigen::Ref<const Mat<T>>&, T*, size_t, MlpScratch<T>*, Mat<T>*);
CARF_INSTANTIATE(float)
CARF_INSTANTIATE(double)
#undef CARF_INSTANTIATE

}  // namespace carf::refer
