#include "carf/refer/attention_keys.h"

namespace carf::refer {

template <typename T>
void KeysForward(const FieldLayout& l, const T* params, InteractionStack<T>* st) {
  const Eigen::Index d = l.config.dim;
  ConstRowVecMap<T> bq(params + l.q.b, d), bk(params + l.k.b, d), bkp(params + l.kp.b, d), bv(params + l.v.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  st->K.noalias() = st->E * wk;
  st->K.noalias() += st->AP * wkp;
  st->K.rowwise() += bk + bkp;
  st->V.noalias() = st->E * wv;
  st->V.rowwise() += bv;
  st->Kq.noalias() = st->K * wq.transpose();
  st->Kqp.noalias() = st->K * wqp.transpose();
  st->c.noalias() = (st->K * bq.transpose()).transpose();
}

template <typename T>
void KeysBackward(const FieldLayout& l, const T* params, const InteractionStack<T>& st, const Mat<T>& dKq,
                  const Mat<T>& dKqp, const RowVec<T>& dc, const Mat<T>& dV, T* grads, KeysGrad<T>* out) {
  const Eigen::Index d = l.config.dim;
  ConstRowVecMap<T> bq(params + l.q.b, d);
  ConstMatMap<T> wq(params + l.q.w, d, d), wqp(params + l.qp.w, d, d), wk(params + l.k.w, d, d),
      wkp(params + l.kp.w, d, d), wv(params + l.v.w, d, d);
  Mat<T> dK = dKq * wq;
  dK.noalias() += dKqp * wqp;
  dK.noalias() += dc.transpose() * bq;
  MatMap<T>(grads + l.q.w, d, d).noalias() += dKq.transpose() * st.K;
  MatMap<T>(grads + l.qp.w, d, d).noalias() += dKqp.transpose() * st.K;
  RowVecMap<T>(grads + l.q.b, d).noalias() += dc * st.K;
  out->dE.noalias() = dK * wk.transpose();
  MatMap<T>(grads + l.k.w, d, d).noalias() += st.E.transpose() * dK;
  RowVecMap<T>(grads + l.k.b, d) += dK.colwise().sum();
  MatMap<T>(grads + l.kp.w, d, d).noalias() += st.AP.transpose() * dK;
  RowVecMap<T>(grads + l.kp.b, d) += dK.colwise().sum();
  out->dAP.noalias() = dK * wkp.transpose();
  out->dE.noalias() += dV * wv.transpose();
  MatMap<T>(grads + l.v.w, d, d).noalias() += st.E.transpose() * dV;
  RowVecMap<T>(grads + l.v.b, d) += dV.colwise().sum();
  out->dots = st.AP.cwiseProduct(out->dAP).rowwise().sum().transpose();
}

#define CARF_INSTANTIATE(T)                                                                                 \
  template void KeysForward<T>(const FieldLayout&, const T*, InteractionStack<T>*);                        \
  template void KeysBackward<T>(const FieldLayout&, const T*, const InteractionStack<T>&, const Mat<T>&, \
                                const Mat<T>&, const RowVec<T>&, const Mat<T>&, T*, KeysGrad<T>*);
CARF_INSTANTIATE(float)
CARF_INSTANTIATE(double)
#undef CARF_INSTANTIATE

}  // namespace carf::refer
