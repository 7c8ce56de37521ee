// Where every trainable tensor of a field lives in the flat parameter vector
// (tensor.h), and its initial values.
//
// Layout, in order (names as in field/field.safetensors; weights in x out):
//   group features: features N x 16
//   group field:  feature_mlp.{0,1,2}.{weight,bias};
//                 position_mlp.*; attn.{q,qp,k,kp,v}.{weight,bias} (qp has no
//                 bias: Q = G Wq + bq + P Wqp); attn.ln.{gamma,beta};
//                 logit_scale (with --logit-scale)
//   group text:   text_mlp.*
//   group camera: camera_mlp.* and, for --cam-fusion post, camera_post.{weight,bias}
// The camera group is empty with --no-cam.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "carf/refer/field_config.h"
#include "carf/refer/tensor.h"

namespace carf::refer {

struct LinearSlot {
  size_t w = 0, b = 0;  // offsets of the in x out weight and the out bias
  int in = 0, out = 0;
  bool has_bias = true;
};
using MlpSlots = std::vector<LinearSlot>;

struct FieldLayout {
  FieldConfig config;
  size_t num_gaussians = 0;
  ParamLayout params;
  size_t features = 0;  // N x feature_dim
  MlpSlots feature_mlp, position_mlp, text_mlp, camera_mlp;
  LinearSlot q, qp, k, kp, v, post;
  size_t ln_gamma = 0, ln_beta = 0;
  size_t logit_scale = 0;  // with config.logit_scale: log of the logits' scale (1 value, init 0)

  static FieldLayout Build(const FieldConfig& config, size_t num_gaussians);
  // Values after the per-Gaussian features (what per-block gradient buffers cover).
  size_t shared_begin() const { return features + num_gaussians * static_cast<size_t>(config.feature_dim); }
};

// Torch's nn.Linear initialisation (weights and biases uniform in +-1/sqrt(in)),
// LayerNorm gamma 1 and beta 0, features 0 (design §6), from `seed`.
template <typename T>
void InitialiseParams(const FieldLayout& layout, uint64_t seed, AlignedVector<T>* params);

}  // namespace carf::refer
