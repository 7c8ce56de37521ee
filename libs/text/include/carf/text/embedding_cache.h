// Query embeddings cached on disk, one file per (model, text).
//
// In a workspace the folder is ws/text_cache/ (kWorkspaceTextCacheDir) and
// queries.json records each query's file as "text_cache/<key>.bin". The key
// is the FNV-1a hash of the model fingerprint and the exact text, so another
// model or an edited query never hits a stale entry; the file also stores
// both and Load() compares them, so a hash collision is a miss, not a wrong
// answer. Files are written atomically (temp + rename).
//
// File layout (little-endian):
//   "CARFEMB1"                 8-byte magic (format version 1)
//   u32 n, bytes               model fingerprint
//   u32 n, bytes               text
//   u32 L, u32 H, i32 dropped  token count, hidden size, truncated pieces
//   i32 ids[L]
//   L × (u32 n, bytes)         token strings
//   f32 token_states[L·H]      row-major
//   f32 sentence[H]
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "carf/text/text_encoder.h"

namespace carf::text {

inline constexpr const char kWorkspaceTextCacheDir[] = "text_cache";

class EmbeddingCache {
 public:
  explicit EmbeddingCache(std::filesystem::path dir) : dir_(std::move(dir)) {}

  // 16 hex digits.
  static std::string Key(std::string_view model_fingerprint, std::string_view text);
  // "<key>.bin", relative to the cache folder.
  static std::filesystem::path FileName(std::string_view model_fingerprint, std::string_view text);

  std::filesystem::path PathFor(std::string_view model_fingerprint, std::string_view text) const {
    return dir_ / FileName(model_fingerprint, text);
  }

  // The cached embedding, or nullopt when absent. A file that is corrupt or
  // belongs to another model/text is a miss (corruption is logged).
  std::optional<TextEmbedding> Load(std::string_view model_fingerprint, std::string_view text) const;

  // Writes the entry atomically, creating the folder; returns its path.
  std::filesystem::path Store(std::string_view model_fingerprint, std::string_view text,
                              const TextEmbedding& embedding) const;

  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

// The embedding of `text`, from the cache when present, else computed with
// `encoder` and stored. `cache_file` (optional) receives the entry's path.
TextEmbedding EncodeWithCache(const TextEncoder& encoder, const EmbeddingCache& cache, std::string_view text,
                              std::filesystem::path* cache_file = nullptr);

}  // namespace carf::text
