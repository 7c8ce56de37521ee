#include "carf/text/embedding_cache.h"

#include <cstring>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/log.h"

namespace carf::text {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'C', 'A', 'R', 'F', 'E', 'M', 'B', '1'};

class Writer {
 public:
  void Bytes(const void* p, size_t n) { out_.append(static_cast<const char*>(p), n); }
  void U32(uint32_t v) { Bytes(&v, sizeof v); }
  void I32(int32_t v) { Bytes(&v, sizeof v); }
  void String(std::string_view s) {
    U32(static_cast<uint32_t>(s.size()));
    Bytes(s.data(), s.size());
  }
  std::string& data() { return out_; }

 private:
  std::string out_;
};

// Bounds-checked reads; any overrun marks the reader failed.
class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  bool Bytes(void* p, size_t n) {
    if (!ok_ || data_.size() - pos_ < n) return ok_ = false;
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  uint32_t U32() {
    uint32_t v = 0;
    Bytes(&v, sizeof v);
    return v;
  }
  int32_t I32() {
    int32_t v = 0;
    Bytes(&v, sizeof v);
    return v;
  }
  std::string String() {
    const uint32_t n = U32();
    if (!ok_ || data_.size() - pos_ < n) {
      ok_ = false;
      return {};
    }
    std::string s(data_.substr(pos_, n));
    pos_ += n;
    return s;
  }
  bool ok() const { return ok_; }
  bool at_end() const { return pos_ == data_.size(); }
  size_t remaining() const { return data_.size() - pos_; }

 private:
  std::string_view data_;
  size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace

std::string EmbeddingCache::Key(std::string_view model_fingerprint, std::string_view text) {
  Fnv1a64 hash;
  const uint64_t n = model_fingerprint.size();
  hash.Update(&n, sizeof n);  // length prefix: ("ab","c") and ("a","bc") differ
  hash.Update(model_fingerprint);
  hash.Update(text);
  std::string hex = hash.Hex();
  if (const size_t colon = hex.rfind(':'); colon != std::string::npos) hex = hex.substr(colon + 1);
  return hex;
}

fs::path EmbeddingCache::FileName(std::string_view model_fingerprint, std::string_view text) {
  return Key(model_fingerprint, text) + ".bin";
}

std::optional<TextEmbedding> EmbeddingCache::Load(std::string_view model_fingerprint,
                                                  std::string_view text) const {
  const fs::path path = PathFor(model_fingerprint, text);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  std::string data;
  try {
    data = ReadFile(path);
  } catch (const Error& e) {
    log::Warn("{}: unreadable embedding cache entry, recomputing ({})", path.string(), e.what());
    return std::nullopt;
  }
  Reader in(data);
  char magic[8] = {};
  in.Bytes(magic, sizeof magic);
  auto corrupt = [&](const char* why) -> std::optional<TextEmbedding> {
    log::Warn("{}: corrupt embedding cache entry ({}), recomputing", path.string(), why);
    return std::nullopt;
  };
  if (!in.ok() || std::memcmp(magic, kMagic, sizeof magic) != 0) return corrupt("bad magic");
  const std::string stored_model = in.String();
  const std::string stored_text = in.String();
  if (!in.ok()) return corrupt("truncated");
  if (stored_model != model_fingerprint || stored_text != text) return std::nullopt;  // collision
  const uint32_t length = in.U32();
  const uint32_t hidden = in.U32();
  TextEmbedding e;
  e.num_dropped_pieces = in.I32();
  if (!in.ok() || length < 2 || hidden == 0 || length > in.remaining() / 4 || hidden > (1u << 20)) {
    return corrupt("bad sizes");
  }
  e.ids.resize(length);
  in.Bytes(e.ids.data(), length * sizeof(int32_t));
  e.tokens.resize(length);
  for (auto& token : e.tokens) token = in.String();
  const size_t floats = static_cast<size_t>(length) * hidden + hidden;
  if (!in.ok() || in.remaining() != floats * sizeof(float)) return corrupt("truncated");
  e.token_states.resize(length, hidden);
  e.sentence.resize(hidden);
  in.Bytes(e.token_states.data(), static_cast<size_t>(length) * hidden * sizeof(float));
  in.Bytes(e.sentence.data(), hidden * sizeof(float));
  if (!in.ok() || !in.at_end()) return corrupt("truncated");
  return e;
}

fs::path EmbeddingCache::Store(std::string_view model_fingerprint, std::string_view text,
                               const TextEmbedding& e) const {
  CARF_ASSERT(e.ids.size() == e.tokens.size());
  CARF_ASSERT(static_cast<size_t>(e.token_states.rows()) == e.ids.size());
  CARF_ASSERT(e.sentence.size() == e.token_states.cols());
  Writer out;
  out.Bytes(kMagic, sizeof kMagic);
  out.String(model_fingerprint);
  out.String(text);
  out.U32(static_cast<uint32_t>(e.ids.size()));
  out.U32(static_cast<uint32_t>(e.token_states.cols()));
  out.I32(e.num_dropped_pieces);
  out.Bytes(e.ids.data(), e.ids.size() * sizeof(int32_t));
  for (const auto& token : e.tokens) out.String(token);
  out.Bytes(e.token_states.data(), static_cast<size_t>(e.token_states.size()) * sizeof(float));
  out.Bytes(e.sentence.data(), static_cast<size_t>(e.sentence.size()) * sizeof(float));

  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) ThrowError("{}: cannot create the embedding cache folder ({})", dir_.string(), ec.message());
  const fs::path path = PathFor(model_fingerprint, text);
  WriteFileAtomic(path, out.data());
  return path;
}

TextEmbedding EncodeWithCache(const TextEncoder& encoder, const EmbeddingCache& cache, std::string_view text,
                              fs::path* cache_file) {
  const std::string& model = encoder.Fingerprint();
  if (cache_file) *cache_file = cache.PathFor(model, text);
  if (std::optional<TextEmbedding> hit = cache.Load(model, text)) return std::move(*hit);
  TextEmbedding e = encoder.Encode(text);
  cache.Store(model, text, e);
  return e;
}

}  // namespace carf::text
