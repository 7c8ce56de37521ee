// The field's building blocks over row blocks: a ReLU MLP (ReLU between
// layers, none after the last) with a forward that keeps what its backward
// needs (a tape) and a backward that adds weight gradients into a flat
// gradient buffer laid out as the params; and LayerNorm's tape.
//
// Rows [r0, r1) of full-height matrices are processed, so blocks of Gaussians
// run on different threads with disjoint outputs; weight gradients go to the
// caller's per-block buffer (summed in block order later).
#pragma once

#include <cstddef>
#include <vector>

#include "carf/refer/field_params.h"
#include "carf/refer/tensor.h"

namespace carf::refer {

// outs[k]: output of layer k for all rows (after the ReLU except the last).
template <typename T>
struct MlpTape {
  std::vector<Mat<T>> outs;
  void Resize(const MlpSlots& mlp, size_t rows);
  const Mat<T>& output() const { return outs.back(); }
};

// Per-thread scratch of a backward pass.
// (one gradient buffer per layer output, so that a step reuses its memory).
template <typename T>
struct MlpScratch {
  std::vector<Mat<T>> dout;
};

template <typename T>
void MlpForward(const MlpSlots& mlp, const T* params, const Mat<T>& x, size_t r0, size_t r1, MlpTape<T>* tape);

// dy: gradient of rows [r0, r1) of the output. Adds dW, db into grads, a
// buffer whose element 0 is parameter `grad_base` of the layout (0 for a full
// gradient vector; a per-block buffer starts later). dx (when non-null)
// receives rows [r0, r1) of the input gradient (resized to the block).
template <typename T>
void MlpBackward(const MlpSlots& mlp, const T* params, const Mat<T>& x, const MlpTape<T>& tape, size_t r0,
                 size_t r1, const Eigen::Ref<const Mat<T>>& dy, T* grads, size_t grad_base, MlpScratch<T>* scratch,
                 Mat<T>* dx);

// What the backward of LayerNorm over each row needs (y = (h - mean) /
// sqrt(var + eps) * gamma + beta; interaction.cc computes both passes per tile).
template <typename T>
struct LayerNormTape {
  Mat<T> xhat;          // rows x d
  Eigen::Matrix<T, Eigen::Dynamic, 1> rstd;  // rows
};

}  // namespace carf::refer
