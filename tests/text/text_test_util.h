// Helpers for the text tests: a safetensors writer and a deterministic tiny
// BERT written from C++ (the PyTorch-generated one lives in bert_reference.py).
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/text/model_location.h"

namespace carf::text::testing {

namespace fs = std::filesystem;

inline fs::path TestDataDir() { return fs::path(CARF_TEXT_TEST_DIR) / "data"; }

struct RawTensor {
  std::string name;
  std::string dtype;  // "F32", "F16", ...
  std::vector<int64_t> shape;
  std::string bytes;
};

inline RawTensor F32Tensor(const std::string& name, std::vector<int64_t> shape, const std::vector<float>& v) {
  RawTensor t{name, "F32", std::move(shape), std::string(v.size() * 4, '\0')};
  std::memcpy(t.bytes.data(), v.data(), t.bytes.size());
  return t;
}

// Writes a safetensors file; `pad_to` aligns the data start (1 = no padding).
inline void WriteSafetensors(const fs::path& path, const std::vector<RawTensor>& tensors, size_t pad_to = 8) {
  nlohmann::json header = nlohmann::json::object();
  size_t offset = 0;
  for (const auto& t : tensors) {
    header[t.name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {offset, offset + t.bytes.size()}}};
    offset += t.bytes.size();
  }
  std::string text = header.dump();
  while ((8 + text.size()) % pad_to != 0) text.push_back(' ');
  std::ofstream out(path, std::ios::binary);
  const uint64_t n = text.size();
  out.write(reinterpret_cast<const char*>(&n), 8);
  out << text;
  for (const auto& t : tensors) out << t.bytes;
}

inline std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

inline void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

struct TinyBertSpec {
  int hidden = 16, heads = 2, intermediate = 32, layers = 2, max_positions = 12;
  int vocab_size = 0;  // embedding rows; 0: one per line of the vocabulary
  uint32_t seed = 7;
  std::vector<std::string> extra_words;  // appended to the vocabulary
};

// A random BERT on tests/text/data/tiny_vocab.txt: config.json, vocab.txt,
// model.safetensors in `dir`.
inline void WriteTinyBert(const fs::path& dir, const TinyBertSpec& spec = {}) {
  fs::create_directories(dir);
  fs::copy_file(TestDataDir() / "tiny_vocab.txt", dir / "vocab.txt", fs::copy_options::overwrite_existing);
  if (!spec.extra_words.empty()) {
    std::ofstream out(dir / "vocab.txt", std::ios::app);
    for (const std::string& w : spec.extra_words) out << w << "\n";
  }
  int vocab_size = 0;
  {
    std::ifstream in(dir / "vocab.txt");
    for (std::string line; std::getline(in, line);) ++vocab_size;
  }
  if (spec.vocab_size > 0) vocab_size = spec.vocab_size;
  const nlohmann::json config = {{"model_type", "bert"},
                                 {"vocab_size", vocab_size},
                                 {"hidden_size", spec.hidden},
                                 {"num_hidden_layers", spec.layers},
                                 {"num_attention_heads", spec.heads},
                                 {"intermediate_size", spec.intermediate},
                                 {"max_position_embeddings", spec.max_positions},
                                 {"type_vocab_size", 2},
                                 {"layer_norm_eps", 1e-12},
                                 {"hidden_act", "gelu"}};
  WriteText(dir / "config.json", config.dump(2));

  std::mt19937 rng(spec.seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  auto random = [&](std::vector<int64_t> shape, float scale, float offset = 0.0f) {
    size_t n = 1;
    for (int64_t d : shape) n *= static_cast<size_t>(d);
    std::vector<float> v(n);
    for (float& x : v) x = offset + scale * normal(rng);
    return v;
  };
  const int64_t h = spec.hidden, inter = spec.intermediate;
  std::vector<RawTensor> t;
  auto add = [&](const std::string& name, std::vector<int64_t> shape, float scale, float offset = 0.0f) {
    t.push_back(F32Tensor(name, shape, random(shape, scale, offset)));
  };
  add("embeddings.word_embeddings.weight", {vocab_size, h}, 1.0f);
  add("embeddings.position_embeddings.weight", {spec.max_positions, h}, 0.5f);
  add("embeddings.token_type_embeddings.weight", {2, h}, 0.5f);
  add("embeddings.LayerNorm.weight", {h}, 0.1f, 1.0f);
  add("embeddings.LayerNorm.bias", {h}, 0.1f);
  for (int i = 0; i < spec.layers; ++i) {
    const std::string p = fmt::format("encoder.layer.{}.", i);
    for (const char* n : {"query", "key", "value"}) {
      add(p + "attention.self." + n + ".weight", {h, h}, 0.4f);
      add(p + "attention.self." + n + ".bias", {h}, 0.1f);
    }
    add(p + "attention.output.dense.weight", {h, h}, 0.3f);
    add(p + "attention.output.dense.bias", {h}, 0.1f);
    add(p + "attention.output.LayerNorm.weight", {h}, 0.1f, 1.0f);
    add(p + "attention.output.LayerNorm.bias", {h}, 0.1f);
    add(p + "intermediate.dense.weight", {inter, h}, 0.3f);
    add(p + "intermediate.dense.bias", {inter}, 0.1f);
    add(p + "output.dense.weight", {h, inter}, 0.2f);
    add(p + "output.dense.bias", {h}, 0.1f);
    add(p + "output.LayerNorm.weight", {h}, 0.1f, 1.0f);
    add(p + "output.LayerNorm.bias", {h}, 0.1f);
  }
  WriteSafetensors(dir / "model.safetensors", t);
}

// The installed default model (or $CARF_TEXT_MODEL), or empty when absent.
inline fs::path InstalledModelDir() {
  const fs::path dir = ResolveTextModelDir();
  for (const char* f : {"config.json", "vocab.txt", "model.safetensors"}) {
    if (!fs::exists(dir / f)) return {};
  }
  return dir;
}

inline bool IsOneLine(const std::string& s) { return !s.empty() && s.find('\n') == std::string::npos; }

}  // namespace carf::text::testing
