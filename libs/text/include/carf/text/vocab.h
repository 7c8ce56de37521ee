// A WordPiece vocabulary (`vocab.txt`): one token per line, the id of a token
// is its zero-based line number. A token listed twice keeps its last id, as
// in the reference loader; trailing "\r" is dropped so CRLF files load.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace carf::text {

// Ids of the special tokens every BERT vocabulary must contain.
struct SpecialTokenIds {
  int32_t pad = -1;   // [PAD]
  int32_t unk = -1;   // [UNK]
  int32_t cls = -1;   // [CLS]
  int32_t sep = -1;   // [SEP]
  int32_t mask = -1;  // [MASK] (optional; -1 when absent)
};

class Vocab {
 public:
  // Throws InputError naming the file when it cannot be read, is empty, or
  // lacks one of [PAD], [UNK], [CLS], [SEP].
  static Vocab Load(const std::filesystem::path& path);
  // Same checks; `source` names the origin in error messages.
  static Vocab FromTokens(std::vector<std::string> tokens, const std::string& source);

  // Id of `token`, or -1.
  int32_t Find(std::string_view token) const;
  bool Contains(std::string_view token) const { return Find(token) >= 0; }
  const std::string& Token(int32_t id) const { return tokens_.at(static_cast<size_t>(id)); }
  // Number of lines (= the largest id + 1).
  size_t size() const { return tokens_.size(); }
  const SpecialTokenIds& special() const { return special_; }
  // Longest token in code points, "##" excluded: bounds the WordPiece search.
  size_t max_token_chars() const { return max_token_chars_; }

 private:
  std::vector<std::string> tokens_;
  std::unordered_map<std::string, int32_t> ids_;
  SpecialTokenIds special_;
  size_t max_token_chars_ = 0;
};

}  // namespace carf::text
