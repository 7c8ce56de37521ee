// BertModel::Load: tensor lookup (name variants), shape checks against the
// config, and conversion into BertWeights.
#include <algorithm>
#include <cstring>
#include <regex>
#include <set>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/text/bert_model.h"
#include "carf/text/safetensors.h"

namespace carf::text {

WeightMatrix WeightMatrix::Mapped(const float* data, Eigen::Index rows, Eigen::Index cols) {
  WeightMatrix m;
  m.data_ = data;
  m.rows_ = rows;
  m.cols_ = cols;
  return m;
}

WeightMatrix WeightMatrix::Owned(std::vector<float> data, Eigen::Index rows, Eigen::Index cols) {
  WeightMatrix m;
  m.owned_ = std::make_shared<std::vector<float>>(std::move(data));
  m.data_ = m.owned_->data();
  m.rows_ = rows;
  m.cols_ = cols;
  return m;
}

namespace {

class TensorReader {
 public:
  explicit TensorReader(const SafetensorsFile& file) : file_(file) {}

  // Finds `name` as written, with the "bert." prefix, and with the old
  // gamma/beta LayerNorm names; checks the shape.
  const TensorInfo& Get(const std::string& name, std::vector<int64_t> shape) {
    std::vector<std::string> candidates;
    for (const std::string& prefix : {std::string(), std::string("bert.")}) {
      candidates.push_back(prefix + name);
      for (const auto& [modern, old] : {std::pair<const char*, const char*>{"LayerNorm.weight", "LayerNorm.gamma"},
                                        {"LayerNorm.bias", "LayerNorm.beta"}}) {
        const size_t n = std::strlen(modern);
        if (name.size() >= n && name.compare(name.size() - n, n, modern) == 0) {
          candidates.push_back(prefix + name.substr(0, name.size() - n) + old);
        }
      }
    }
    const TensorInfo* info = nullptr;
    for (const std::string& c : candidates) {
      if ((info = file_.Find(c))) break;
    }
    if (!info) {
      ThrowInput("{}: missing tensor \"{}\" (not a BERT model, or config.json does not match it)",
                 file_.path().string(), name);
    }
    if (info->shape != shape) {
      TensorInfo expected;
      expected.shape = shape;
      ThrowInput("{}: tensor \"{}\" has shape {}, config.json implies {}", file_.path().string(),
                 info->name, info->ShapeString(), expected.ShapeString());
    }
    if (info->dtype != DType::kF32 && info->dtype != DType::kF16 && info->dtype != DType::kBF16) {
      ThrowInput("{}: tensor \"{}\" has dtype {}, expected F32, F16 or BF16", file_.path().string(),
                 info->name, DTypeName(info->dtype));
    }
    return *info;
  }

  WeightMatrix Matrix(const std::string& name, int64_t rows, int64_t cols) {
    const TensorInfo& info = Get(name, {rows, cols});
    if (const float* mapped = file_.MappedFloats(info)) return WeightMatrix::Mapped(mapped, rows, cols);
    return WeightMatrix::Owned(file_.ReadFloats(info), rows, cols);
  }

  Eigen::RowVectorXf Vector(const std::string& name, int64_t size) {
    const std::vector<float> v = file_.ReadFloats(Get(name, {size}));
    return Eigen::Map<const Eigen::RowVectorXf>(v.data(), size);
  }

  LinearWeights Linear(const std::string& prefix, int64_t out, int64_t in) {
    return {Matrix(prefix + ".weight", out, in), Vector(prefix + ".bias", out)};
  }

  LayerNormWeights Norm(const std::string& prefix, int64_t size) {
    return {Vector(prefix + ".weight", size), Vector(prefix + ".bias", size)};
  }

  // Query, key and value projections stacked into one [3H, H] matrix so one
  // product computes all three.
  LinearWeights StackedQkv(const std::string& prefix, int64_t hidden) {
    std::vector<float> weight(static_cast<size_t>(3 * hidden * hidden));
    Eigen::RowVectorXf bias(3 * hidden);
    int part = 0;
    for (const char* which : {"query", "key", "value"}) {
      const std::string p = prefix + "." + which;
      const std::vector<float> w = file_.ReadFloats(Get(p + ".weight", {hidden, hidden}));
      std::copy(w.begin(), w.end(), weight.begin() + part * hidden * hidden);
      bias.segment(part * hidden, hidden) = Vector(p + ".bias", hidden);
      ++part;
    }
    return {WeightMatrix::Owned(std::move(weight), 3 * hidden, hidden), bias};
  }

 private:
  const SafetensorsFile& file_;
};

}  // namespace

BertModel BertModel::Load(const BertConfig& config, const std::filesystem::path& safetensors_path) {
  BertModel model;
  model.config_ = config;
  model.file_ = SafetensorsFile::Open(safetensors_path);
  TensorReader reader(*model.file_);
  const int64_t h = config.hidden_size;
  const int64_t inter = config.intermediate_size;

  BertWeights& w = model.weights_;
  w.word_embeddings = reader.Matrix("embeddings.word_embeddings.weight", config.vocab_size, h);
  w.position_embeddings =
      reader.Matrix("embeddings.position_embeddings.weight", config.max_position_embeddings, h);
  w.token_type_embeddings =
      reader.Matrix("embeddings.token_type_embeddings.weight", config.type_vocab_size, h);
  w.embedding_norm = reader.Norm("embeddings.LayerNorm", h);
  for (int i = 0; i < config.num_hidden_layers; ++i) {
    const std::string p = fmt::format("encoder.layer.{}", i);
    EncoderLayerWeights layer;
    layer.qkv = reader.StackedQkv(p + ".attention.self", h);
    layer.attention_output = reader.Linear(p + ".attention.output.dense", h, h);
    layer.attention_norm = reader.Norm(p + ".attention.output.LayerNorm", h);
    layer.intermediate = reader.Linear(p + ".intermediate.dense", inter, h);
    layer.output = reader.Linear(p + ".output.dense", h, inter);
    layer.output_norm = reader.Norm(p + ".output.LayerNorm", h);
    w.layers.push_back(std::move(layer));
  }

  // More layers in the file than in the config is almost always a config
  // mismatch; say so instead of silently using a prefix of the network.
  static const std::regex kLayerName(R"((?:bert\.)?encoder\.layer\.(\d+)\..*)");
  int max_layer = -1;
  for (const auto& [name, info] : model.file_->tensors()) {
    std::smatch m;
    if (std::regex_match(name, m, kLayerName)) max_layer = std::max(max_layer, std::stoi(m[1].str()));
  }
  if (max_layer + 1 > config.num_hidden_layers) {
    log::Warn("{}: holds {} encoder layers but config.json has num_hidden_layers = {}; using the first {}",
              safetensors_path.string(), max_layer + 1, config.num_hidden_layers, config.num_hidden_layers);
  }
  return model;
}

}  // namespace carf::text
