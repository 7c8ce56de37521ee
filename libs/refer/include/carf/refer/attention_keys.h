// The word-sized algebra of the field's cross-attention (design notes §6,
// interaction.cc): everything between the sums over Gaussians, W x d in all
// (W the step's stacked words), on the calling thread. Shared by the CPU
// model and the CUDA backend, which runs the N-sized products on the device
// and this part on the host.
//
//   K = E Wk + bk + AP Wkp + bkp;  V = E Wv + bv;  Kq = K Wq^T;  Kqp = K Wqp^T;  c = K bq
#pragma once

#include "carf/refer/field_model.h"

namespace carf::refer {

// Fills st->K, V, Kq, Kqp and c from st->E and st->AP.
template <typename T>
void KeysForward(const FieldLayout& layout, const T* params, InteractionStack<T>* st);

// The keys' backward: from dL/dKq, dL/dKqp, dL/dc and dL/dV (W x d, W),
// adds the q, qp, k, kp and v weight gradients into grads and returns dE
// (W x d, through the keys and values), dAP (W x d) and, per word, dots =
// AP . dAP: the softmax over Gaussians' sum of A dA, which needs no pass
// over the Gaussians.
template <typename T>
struct KeysGrad {
  Mat<T> dE, dAP;
  RowVec<T> dots;
};
template <typename T>
void KeysBackward(const FieldLayout& layout, const T* params, const InteractionStack<T>& st, const Mat<T>& dKq,
                  const Mat<T>& dKqp, const RowVec<T>& dc, const Mat<T>& dV, T* grads, KeysGrad<T>* out);

}  // namespace carf::refer
