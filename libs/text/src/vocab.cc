#include "carf/text/vocab.h"

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/text/unicode.h"

namespace carf::text {

Vocab Vocab::Load(const std::filesystem::path& path) {
  const std::string data = ReadFile(path);
  std::vector<std::string> tokens;
  size_t start = 0;
  while (start < data.size()) {
    size_t end = data.find('\n', start);
    if (end == std::string::npos) end = data.size();
    size_t stop = end;
    if (stop > start && data[stop - 1] == '\r') --stop;
    tokens.emplace_back(data, start, stop - start);
    start = end + 1;
  }
  return FromTokens(std::move(tokens), path.string());
}

Vocab Vocab::FromTokens(std::vector<std::string> tokens, const std::string& source) {
  if (tokens.empty()) ThrowInput("{}: empty vocabulary", source);
  Vocab vocab;
  vocab.tokens_ = std::move(tokens);
  vocab.ids_.reserve(vocab.tokens_.size());
  for (size_t i = 0; i < vocab.tokens_.size(); ++i) {
    const std::string& token = vocab.tokens_[i];
    vocab.ids_[token] = static_cast<int32_t>(i);
    std::string_view body = token;
    if (body.substr(0, 2) == "##") body.remove_prefix(2);
    vocab.max_token_chars_ = std::max(vocab.max_token_chars_, DecodeUtf8(body).size());
  }
  std::string missing;
  auto require = [&](const char* name, int32_t& id) {
    id = vocab.Find(name);
    if (id < 0) missing += (missing.empty() ? "" : ", ") + std::string(name);
  };
  require("[PAD]", vocab.special_.pad);
  require("[UNK]", vocab.special_.unk);
  require("[CLS]", vocab.special_.cls);
  require("[SEP]", vocab.special_.sep);
  if (!missing.empty()) {
    ThrowInput("{}: vocabulary lacks the special token(s) {} (not a BERT WordPiece vocab.txt?)",
               source, missing);
  }
  vocab.special_.mask = vocab.Find("[MASK]");
  return vocab;
}

int32_t Vocab::Find(std::string_view token) const {
  // C++17 unordered_map has no heterogeneous lookup; the copy is short.
  const auto it = ids_.find(std::string(token));
  return it == ids_.end() ? -1 : it->second;
}

}  // namespace carf::text
