// A BERT encoder (embeddings + N post-LayerNorm transformer layers) on the
// CPU with Eigen, loaded from safetensors.
//
// Shapes (H = hidden_size, I = intermediate_size, B sequences of length L):
//   input   ids B×L (int32, padded), attention mask B×L (1 = token, 0 = padding)
//   output  last layer's states, (B·L)×H row-major; row b·L + t is token t of
//           sequence b. Rows of padding positions are computed but meaningless.
//
// Tensor names follow Hugging Face's BertModel, with or without the "bert."
// prefix, and with LayerNorm.weight/bias or the older LayerNorm.gamma/beta.
// Linear weights are [out, in] as stored by PyTorch (y = x Wᵀ + b). F32
// weights are used in place from the memory map; F16/BF16 are widened once.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "carf/text/bert_config.h"

namespace carf::text {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class SafetensorsFile;

// A row-major matrix that either points into the safetensors mapping or owns
// widened data.
class WeightMatrix {
 public:
  Eigen::Map<const RowMatrixXf> matrix() const { return {data_, rows_, cols_}; }
  const float* row(Eigen::Index r) const { return data_ + r * cols_; }
  Eigen::Index rows() const { return rows_; }
  Eigen::Index cols() const { return cols_; }

  static WeightMatrix Mapped(const float* data, Eigen::Index rows, Eigen::Index cols);
  static WeightMatrix Owned(std::vector<float> data, Eigen::Index rows, Eigen::Index cols);

 private:
  const float* data_ = nullptr;
  Eigen::Index rows_ = 0, cols_ = 0;
  std::shared_ptr<std::vector<float>> owned_;
};

struct LinearWeights {
  WeightMatrix weight;  // [out, in]
  Eigen::RowVectorXf bias;
};

struct LayerNormWeights {
  Eigen::RowVectorXf gamma, beta;
};

struct EncoderLayerWeights {
  LinearWeights qkv;  // query, key and value stacked: [3H, H]
  LinearWeights attention_output;
  LayerNormWeights attention_norm;
  LinearWeights intermediate;  // [I, H]
  LinearWeights output;        // [H, I]
  LayerNormWeights output_norm;
};

struct BertWeights {
  WeightMatrix word_embeddings;        // [vocab, H]
  WeightMatrix position_embeddings;    // [max_positions, H]
  WeightMatrix token_type_embeddings;  // [type_vocab, H]
  LayerNormWeights embedding_norm;
  std::vector<EncoderLayerWeights> layers;
};

class BertModel {
 public:
  // Loads and checks every tensor against `config`; throws InputError naming
  // the safetensors file for a missing tensor, a shape mismatch or an
  // unsupported dtype.
  static BertModel Load(const BertConfig& config, const std::filesystem::path& safetensors_path);

  // Runs `batch` sequences of `length` tokens. `ids` and `attention_mask`
  // are batch×length row-major; an empty mask means no padding. Token type 0
  // everywhere (single-segment input). Throws InputError for ids outside the
  // vocabulary, length above max_position_embeddings, or a sequence with no
  // unmasked token.
  RowMatrixXf Forward(const std::vector<int32_t>& ids, const std::vector<uint8_t>& attention_mask,
                      int batch, int length) const;

  // One unpadded sequence: L×H.
  RowMatrixXf Forward(const std::vector<int32_t>& ids) const;

  const BertConfig& config() const { return config_; }
  const BertWeights& weights() const { return weights_; }
  const std::shared_ptr<const SafetensorsFile>& file() const { return file_; }

 private:
  BertConfig config_;
  BertWeights weights_;
  std::shared_ptr<const SafetensorsFile> file_;  // keeps mapped weights alive
};

}  // namespace carf::text
