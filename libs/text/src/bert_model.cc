// BertModel::Forward.
//
// Work mapping: one thread; every linear layer is a single Eigen GEMM over all
// B·L token rows (row-major activations times the transposed [out, in]
// weight), attention is one L×L score block per (sequence, head). Activations
// stay row-major so a token is a contiguous row and per-token LayerNorm is a
// row operation.
#include <cmath>
#include <limits>

#include <unsupported/Eigen/SpecialFunctions>

#include "carf/core/error.h"
#include "carf/text/bert_model.h"

namespace carf::text {

namespace {

void AddLinear(const RowMatrixXf& x, const LinearWeights& linear, RowMatrixXf& y) {
  y.noalias() = x * linear.weight.matrix().transpose();
  y.rowwise() += linear.bias;
}

// y ← LayerNorm(y) row by row (biased variance, like PyTorch).
void LayerNormRows(RowMatrixXf& y, const LayerNormWeights& norm, float eps) {
  const float inv_cols = 1.0f / static_cast<float>(y.cols());
  for (Eigen::Index r = 0; r < y.rows(); ++r) {
    auto row = y.row(r);
    const float mean = row.sum() * inv_cols;
    row.array() -= mean;
    const float variance = row.squaredNorm() * inv_cols;
    const float scale = 1.0f / std::sqrt(variance + eps);
    row = (row.array() * scale * norm.gamma.array() + norm.beta.array()).matrix();
  }
}

void Activate(RowMatrixXf& y, Activation activation) {
  auto a = y.array();
  switch (activation) {
    case Activation::kGeluErf:
      a = 0.5f * a * (1.0f + (a * static_cast<float>(M_SQRT1_2)).erf());
      break;
    case Activation::kGeluTanh: {
      const float k = std::sqrt(2.0f / static_cast<float>(M_PI));
      a = 0.5f * a * (1.0f + (k * (a + 0.044715f * a.cube())).tanh());
      break;
    }
    case Activation::kRelu:
      a = a.max(0.0f);
      break;
  }
}

}  // namespace

RowMatrixXf BertModel::Forward(const std::vector<int32_t>& ids) const {
  return Forward(ids, {}, 1, static_cast<int>(ids.size()));
}

RowMatrixXf BertModel::Forward(const std::vector<int32_t>& ids, const std::vector<uint8_t>& attention_mask,
                               int batch, int length) const {
  const BertConfig& c = config_;
  if (batch <= 0 || length <= 0) ThrowInput("text encoder: empty input ({} x {} tokens)", batch, length);
  const size_t n = static_cast<size_t>(batch) * static_cast<size_t>(length);
  if (ids.size() != n) ThrowInput("text encoder: {} ids for {} x {} tokens", ids.size(), batch, length);
  if (!attention_mask.empty() && attention_mask.size() != n) {
    ThrowInput("text encoder: attention mask has {} entries for {} tokens", attention_mask.size(), n);
  }
  if (length > c.max_position_embeddings) {
    ThrowInput("text encoder: {} tokens exceed the model's {} positions", length, c.max_position_embeddings);
  }
  for (int32_t id : ids) {
    if (id < 0 || id >= c.vocab_size) ThrowInput("text encoder: token id {} outside [0, {})", id, c.vocab_size);
  }
  auto masked = [&](size_t i) { return !attention_mask.empty() && attention_mask[i] == 0; };
  for (int b = 0; b < batch; ++b) {
    bool any = false;
    for (int t = 0; t < length; ++t) any = any || !masked(static_cast<size_t>(b) * length + t);
    if (!any) ThrowInput("text encoder: sequence {} of the batch is all padding", b);
  }

  const Eigen::Index h = c.hidden_size;
  const Eigen::Index d = c.head_dim();
  const auto rows = static_cast<Eigen::Index>(n);
  const BertWeights& w = weights_;

  RowMatrixXf x(rows, h);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index t = r % length;
    x.row(r) = Eigen::Map<const Eigen::RowVectorXf>(w.word_embeddings.row(ids[r]), h) +
               Eigen::Map<const Eigen::RowVectorXf>(w.position_embeddings.row(t), h) +
               Eigen::Map<const Eigen::RowVectorXf>(w.token_type_embeddings.row(0), h);
  }
  LayerNormRows(x, w.embedding_norm, c.layer_norm_eps);

  RowMatrixXf qkv(rows, 3 * h), context(rows, h), attended(rows, h), inner(rows, c.intermediate_size);
  RowMatrixXf scores(length, length);
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  constexpr float kMinusInf = -std::numeric_limits<float>::infinity();

  for (const EncoderLayerWeights& layer : w.layers) {
    AddLinear(x, layer.qkv, qkv);
    for (int b = 0; b < batch; ++b) {
      const Eigen::Index r0 = static_cast<Eigen::Index>(b) * length;
      for (int head = 0; head < c.num_attention_heads; ++head) {
        const auto q = qkv.block(r0, head * d, length, d);
        const auto k = qkv.block(r0, h + head * d, length, d);
        const auto v = qkv.block(r0, 2 * h + head * d, length, d);
        scores.noalias() = q * k.transpose();
        // Softmax over keys; padding keys get weight exactly 0.
        for (Eigen::Index i = 0; i < length; ++i) {
          auto s = scores.row(i);
          s *= scale;
          if (!attention_mask.empty()) {
            for (Eigen::Index j = 0; j < length; ++j) {
              if (masked(static_cast<size_t>(r0 + j))) s(j) = kMinusInf;
            }
          }
          s.array() = (s.array() - s.maxCoeff()).exp();
          s /= s.sum();
        }
        context.block(r0, head * d, length, d).noalias() = scores * v;
      }
    }
    AddLinear(context, layer.attention_output, attended);
    attended += x;
    LayerNormRows(attended, layer.attention_norm, c.layer_norm_eps);

    AddLinear(attended, layer.intermediate, inner);
    Activate(inner, c.hidden_act);
    AddLinear(inner, layer.output, x);
    x += attended;
    LayerNormRows(x, layer.output_norm, c.layer_norm_eps);
  }
  return x;
}

}  // namespace carf::text
