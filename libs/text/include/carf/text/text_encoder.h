// The frozen text encoder used by the referring field: tokenizer + BERT,
// loaded from a Hugging Face model folder:
//   config.json, vocab.txt, model.safetensors   (required)
//   tokenizer_config.json                        (optional: lower-casing, accents, model_max_length)
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "carf/text/bert_model.h"
#include "carf/text/bert_tokenizer.h"

namespace carf::text {

struct TextEmbedding {
  std::vector<int32_t> ids;         // [CLS] pieces [SEP]
  std::vector<std::string> tokens;  // vocabulary strings of `ids`
  RowMatrixXf token_states;         // ids.size() × H: last layer, [CLS] and [SEP] rows included
  Eigen::RowVectorXf sentence;      // mean of all token_states rows (padding never included), not normalised
  int num_dropped_pieces = 0;       // > 0 when the text was truncated to the model's length

  int num_tokens() const { return static_cast<int>(ids.size()); }
  // The word rows (without [CLS]/[SEP]): (L-2) × H. What the referring field uses.
  RowMatrixXf WordStates() const { return token_states.middleRows(1, token_states.rows() - 2); }
};

struct TextEncoderOptions {
  // Longest tokenized query incl. [CLS]/[SEP]; 0 = the model's limit
  // (max_position_embeddings, lowered by tokenizer_config.json's model_max_length).
  int max_length = 0;
};

class TextEncoder {
 public:
  // Throws InputError naming the offending file when the folder is incomplete
  // or a file is corrupt or inconsistent with config.json.
  static std::unique_ptr<TextEncoder> Load(const std::filesystem::path& model_dir,
                                           const TextEncoderOptions& options = {});

  TextEmbedding Encode(std::string_view text) const;
  // Encodes several texts in one padded batch (attention-masked); equal to
  // encoding each alone up to float rounding.
  std::vector<TextEmbedding> EncodeBatch(const std::vector<std::string>& texts) const;

  const BertTokenizer& tokenizer() const { return tokenizer_; }
  const BertModel& model() const { return model_; }
  int hidden_size() const { return model_.config().hidden_size; }
  int max_length() const { return max_length_; }
  const std::filesystem::path& model_dir() const { return model_dir_; }

  // "fnv1a64:<hex>" over config.json, vocab.txt, tokenizer_config.json and the
  // weights' bytes: identifies the model in cache keys. Computed on first use
  // (reads the weights once, ~0.1 s for the default model).
  const std::string& Fingerprint() const;

 private:
  TextEncoder(std::filesystem::path dir, BertTokenizer tokenizer, BertModel model, int max_length);

  std::filesystem::path model_dir_;
  BertTokenizer tokenizer_;
  BertModel model_;
  int max_length_;
  mutable std::once_flag fingerprint_once_;
  mutable std::string fingerprint_;
};

}  // namespace carf::text
