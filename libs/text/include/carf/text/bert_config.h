// The subset of a Hugging Face BERT `config.json` the encoder needs.
#pragma once

#include <filesystem>
#include <string>

namespace carf::text {

enum class Activation { kGeluErf, kGeluTanh, kRelu };

struct BertConfig {
  int vocab_size = 30522;
  int hidden_size = 768;
  int num_hidden_layers = 12;
  int num_attention_heads = 12;
  int intermediate_size = 3072;
  int max_position_embeddings = 512;
  int type_vocab_size = 2;
  float layer_norm_eps = 1e-12f;
  // "gelu" (erf, BERT's), "gelu_new"/"gelu_pytorch_tanh" (tanh approximation), "relu".
  Activation hidden_act = Activation::kGeluErf;

  int head_dim() const { return hidden_size / num_attention_heads; }

  // Throws InputError naming the file for unreadable JSON, missing or
  // non-positive sizes, hidden_size not divisible by the head count, or an
  // unsupported activation / position embedding type.
  static BertConfig Load(const std::filesystem::path& path);
};

}  // namespace carf::text
