#include "carf/text/text_encoder.h"

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/text/safetensors.h"

namespace carf::text {

namespace fs = std::filesystem;

namespace {

// model_max_length from tokenizer_config.json, or 0 when absent/unset.
int TokenizerMaxLength(const fs::path& model_dir) {
  const fs::path path = model_dir / "tokenizer_config.json";
  if (!fs::exists(path)) return 0;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(path), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return 0;  // TokenizerOptions already reported malformed JSON
  const auto it = j.find("model_max_length");
  // Tokenizers without a limit store a huge sentinel (1e30).
  if (it == j.end() || !it->is_number() || it->get<double>() <= 0 || it->get<double>() > 1e6) return 0;
  return static_cast<int>(it->get<double>());
}

TextEmbedding MakeEmbedding(TokenizedText tokenized, RowMatrixXf states) {
  TextEmbedding e;
  e.ids = std::move(tokenized.ids);
  e.tokens = std::move(tokenized.tokens);
  e.num_dropped_pieces = tokenized.num_dropped_pieces;
  e.token_states = std::move(states);
  e.sentence = e.token_states.colwise().mean();
  return e;
}

}  // namespace

TextEncoder::TextEncoder(fs::path dir, BertTokenizer tokenizer, BertModel model, int max_length)
    : model_dir_(std::move(dir)), tokenizer_(std::move(tokenizer)), model_(std::move(model)),
      max_length_(max_length) {}

std::unique_ptr<TextEncoder> TextEncoder::Load(const fs::path& model_dir, const TextEncoderOptions& options) {
  if (!fs::is_directory(model_dir)) {
    ThrowInput("{}: text model folder not found (run scripts/fetch_text_model.sh, or pass --text-model DIR)",
               model_dir.string());
  }
  for (const char* required : {"config.json", "vocab.txt", "model.safetensors"}) {
    if (!fs::exists(model_dir / required)) {
      ThrowInput("{}: missing (a text model folder needs config.json, vocab.txt and model.safetensors)",
                 (model_dir / required).string());
    }
  }
  const BertConfig config = BertConfig::Load(model_dir / "config.json");
  BertTokenizer tokenizer = BertTokenizer::FromModelDir(model_dir);
  // Token ids index the embedding rows. More tokens than rows cannot work; far
  // fewer means a vocab.txt of another model (e.g. a cased one beside an
  // uncased model) that would embed garbage, or a truncated one. A few rows
  // more than tokens are legitimate only as padding: some models pad the
  // embedding to a multiple of P (8 ... 128), so the rows are such a multiple
  // and the shortfall is below P.
  const size_t tokens = tokenizer.vocab().size(), rows = static_cast<size_t>(config.vocab_size);
  bool padded = rows == tokens;
  for (size_t p = 8; p <= 128 && !padded && rows > tokens; p *= 2) padded = rows % p == 0 && rows - tokens < p;
  if (!padded) {
    ThrowInput("{}: {} tokens but config.json has vocab_size {} (a vocab.txt of another model?)",
               (model_dir / "vocab.txt").string(), tokens, rows);
  }
  BertModel model = BertModel::Load(config, model_dir / "model.safetensors");

  int max_length = config.max_position_embeddings;
  if (const int m = TokenizerMaxLength(model_dir); m > 0) max_length = std::min(max_length, m);
  if (options.max_length > 0) max_length = std::min(max_length, options.max_length);
  if (max_length < 2) ThrowInput("text encoder: max length {} leaves no room for [CLS]/[SEP]", max_length);
  return std::unique_ptr<TextEncoder>(
      new TextEncoder(model_dir, std::move(tokenizer), std::move(model), max_length));
}

TextEmbedding TextEncoder::Encode(std::string_view text) const {
  TokenizedText tokenized = tokenizer_.Encode(text, max_length_);
  RowMatrixXf states = model_.Forward(tokenized.ids);
  return MakeEmbedding(std::move(tokenized), std::move(states));
}

std::vector<TextEmbedding> TextEncoder::EncodeBatch(const std::vector<std::string>& texts) const {
  if (texts.empty()) return {};
  std::vector<TokenizedText> tokenized;
  int length = 0;
  for (const std::string& t : texts) {
    tokenized.push_back(tokenizer_.Encode(t, max_length_));
    length = std::max(length, static_cast<int>(tokenized.back().ids.size()));
  }
  const int batch = static_cast<int>(texts.size());
  const int32_t pad = tokenizer_.vocab().special().pad;
  std::vector<int32_t> ids(static_cast<size_t>(batch) * length, pad);
  std::vector<uint8_t> mask(ids.size(), 0);
  for (int b = 0; b < batch; ++b) {
    const auto& seq = tokenized[b].ids;
    std::copy(seq.begin(), seq.end(), ids.begin() + static_cast<size_t>(b) * length);
    std::fill_n(mask.begin() + static_cast<size_t>(b) * length, seq.size(), 1);
  }
  const RowMatrixXf states = model_.Forward(ids, mask, batch, length);
  std::vector<TextEmbedding> out;
  out.reserve(texts.size());
  for (int b = 0; b < batch; ++b) {
    const auto rows = static_cast<Eigen::Index>(tokenized[b].ids.size());
    out.push_back(MakeEmbedding(std::move(tokenized[b]), states.middleRows(b * length, rows)));
  }
  return out;
}

const std::string& TextEncoder::Fingerprint() const {
  std::call_once(fingerprint_once_, [this] {
    Fnv1a64 hash;
    for (const char* name : {"config.json", "vocab.txt", "tokenizer_config.json"}) {
      const fs::path path = model_dir_ / name;
      const std::string bytes = fs::exists(path) ? ReadFile(path) : std::string();
      hash.Update(name);
      const uint64_t size = bytes.size();
      hash.Update(&size, sizeof size);
      hash.Update(bytes);
    }
    // The weights as mapped (what this encoder actually uses).
    const SafetensorsFile& file = *model_.file();
    for (const auto& [name, info] : file.tensors()) {
      hash.Update(name);
      hash.Update(file.Data(info), info.num_bytes);
    }
    fingerprint_ = hash.Hex();
    if (fingerprint_.rfind("fnv1a64:", 0) != 0) fingerprint_ = "fnv1a64:" + fingerprint_;
  });
  return fingerprint_;
}

}  // namespace carf::text
