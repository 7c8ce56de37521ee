#include "carf/text/bert_config.h"

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf::text {

BertConfig BertConfig::Load(const std::filesystem::path& path) {
  const std::string name = path.string();
  const nlohmann::json j = ReadJsonFile(path);
  if (!j.is_object()) ThrowInput("{}: expected a JSON object", name);

  BertConfig c;
  auto read_int = [&](const char* key, int& value, bool required) {
    const auto it = j.find(key);
    if (it == j.end()) {
      if (required) ThrowInput("{}: missing \"{}\"", name, key);
      return;
    }
    if (!it->is_number_integer() || it->get<int64_t>() <= 0 || it->get<int64_t>() > (1 << 24)) {
      ThrowInput("{}: \"{}\" must be a positive integer", name, key);
    }
    value = it->get<int>();
  };
  read_int("vocab_size", c.vocab_size, true);
  read_int("hidden_size", c.hidden_size, true);
  read_int("num_hidden_layers", c.num_hidden_layers, true);
  read_int("num_attention_heads", c.num_attention_heads, true);
  read_int("intermediate_size", c.intermediate_size, true);
  read_int("max_position_embeddings", c.max_position_embeddings, true);
  read_int("type_vocab_size", c.type_vocab_size, false);
  if (const auto it = j.find("layer_norm_eps"); it != j.end()) {
    if (!it->is_number() || it->get<double>() <= 0) ThrowInput("{}: \"layer_norm_eps\" must be > 0", name);
    c.layer_norm_eps = it->get<float>();
  }
  if (c.hidden_size % c.num_attention_heads != 0) {
    ThrowInput("{}: hidden_size {} is not a multiple of num_attention_heads {}", name, c.hidden_size,
               c.num_attention_heads);
  }
  if (const auto it = j.find("hidden_act"); it != j.end()) {
    const std::string act = it->is_string() ? it->get<std::string>() : "";
    if (act == "gelu") {
      c.hidden_act = Activation::kGeluErf;
    } else if (act == "gelu_new" || act == "gelu_pytorch_tanh") {
      c.hidden_act = Activation::kGeluTanh;
    } else if (act == "relu") {
      c.hidden_act = Activation::kRelu;
    } else {
      ThrowInput("{}: unsupported hidden_act \"{}\" (gelu, gelu_new, gelu_pytorch_tanh, relu)", name, act);
    }
  }
  if (const auto it = j.find("position_embedding_type"); it != j.end() && !it->is_null()) {
    if (!it->is_string() || it->get<std::string>() != "absolute") {
      ThrowInput("{}: only absolute position embeddings are supported", name);
    }
  }
  if (const auto it = j.find("model_type"); it != j.end() && it->is_string()) {
    const std::string type = it->get<std::string>();
    if (type != "bert") ThrowInput("{}: model_type \"{}\" is not a BERT encoder", name, type);
  }
  return c;
}

}  // namespace carf::text
