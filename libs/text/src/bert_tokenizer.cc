#include "carf/text/bert_tokenizer.h"

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"
#include "carf/text/unicode.h"

namespace carf::text {

namespace {

// Drops NUL, U+FFFD and control characters; maps every whitespace to ' '.
std::u32string CleanText(std::u32string_view text) {
  std::u32string out;
  out.reserve(text.size());
  for (char32_t c : text) {
    if (c == 0 || c == 0xFFFD || IsBertControl(c)) continue;
    out.push_back(IsBertWhitespace(c) ? U' ' : c);
  }
  return out;
}

std::u32string SpaceCjk(std::u32string_view text) {
  std::u32string out;
  out.reserve(text.size());
  for (char32_t c : text) {
    if (IsCjkIdeograph(c)) {
      out.push_back(' ');
      out.push_back(c);
      out.push_back(' ');
    } else {
      out.push_back(c);
    }
  }
  return out;
}

// Splits on runs of whitespace (after CleanText only ' ' remains, but the
// check stays general).
std::vector<std::u32string> SplitWhitespace(std::u32string_view text) {
  std::vector<std::u32string> words;
  size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && IsBertWhitespace(text[i])) ++i;
    size_t j = i;
    while (j < text.size() && !IsBertWhitespace(text[j])) ++j;
    if (j > i) words.emplace_back(text.substr(i, j - i));
    i = j;
  }
  return words;
}

std::u32string StripAccents(std::u32string_view word) {
  const std::u32string decomposed = Nfd(word);
  std::u32string out;
  out.reserve(decomposed.size());
  for (char32_t c : decomposed) {
    if (!IsNonspacingMark(c)) out.push_back(c);
  }
  return out;
}

// At most `max_bytes` of `text` for a log line, cut at a character boundary.
std::string Excerpt(std::string_view text, size_t max_bytes) {
  if (text.size() <= max_bytes) return std::string(text);
  size_t cut = max_bytes - 3;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return std::string(text.substr(0, cut)) + "...";
}

}  // namespace

TokenizerOptions TokenizerOptions::FromModelDir(const std::filesystem::path& model_dir) {
  TokenizerOptions options;
  const std::filesystem::path path = model_dir / "tokenizer_config.json";
  if (!std::filesystem::exists(path)) return options;
  const nlohmann::json config = ReadJsonFile(path);
  if (!config.is_object()) ThrowInput("{}: expected a JSON object", path.string());
  auto read_bool = [&](const char* key, bool& value) {
    const auto it = config.find(key);
    if (it == config.end() || it->is_null()) return false;
    if (!it->is_boolean()) ThrowInput("{}: \"{}\" must be true, false or null", path.string(), key);
    value = it->get<bool>();
    return true;
  };
  read_bool("do_lower_case", options.lower_case);
  // strip_accents null/absent: follows do_lower_case, as in the reference.
  if (!read_bool("strip_accents", options.strip_accents)) options.strip_accents = options.lower_case;
  read_bool("tokenize_chinese_chars", options.tokenize_chinese_chars);
  return options;
}

std::vector<std::string> BasicTokenize(std::string_view text, const TokenizerOptions& options) {
  std::u32string cleaned = CleanText(DecodeUtf8(text));
  if (options.tokenize_chinese_chars) cleaned = SpaceCjk(cleaned);
  std::vector<std::string> tokens;
  for (std::u32string word : SplitWhitespace(cleaned)) {
    if (options.lower_case) word = ToLowerCase(word);
    if (options.strip_accents) word = StripAccents(word);
    // Every punctuation mark is its own token; runs between marks are words.
    std::u32string current;
    for (char32_t c : word) {
      if (IsBertPunctuation(c)) {
        if (!current.empty()) tokens.push_back(EncodeUtf8(current));
        current.clear();
        tokens.push_back(EncodeUtf8(std::u32string(1, c)));
      } else {
        current.push_back(c);
      }
    }
    if (!current.empty()) tokens.push_back(EncodeUtf8(current));
  }
  return tokens;
}

void WordPiece(std::string_view word, const Vocab& vocab, int max_input_chars,
               std::vector<int32_t>& ids_out) {
  const std::u32string chars = DecodeUtf8(word);
  if (chars.empty()) return;
  if (static_cast<int>(chars.size()) > max_input_chars) {
    ids_out.push_back(vocab.special().unk);
    return;
  }
  // Greedy longest match first; a piece never exceeds the vocabulary's longest
  // token, which bounds the search for long words.
  const size_t first_out = ids_out.size();
  size_t start = 0;
  std::string candidate;
  while (start < chars.size()) {
    size_t end = std::min(chars.size(), start + std::max<size_t>(vocab.max_token_chars(), 1));
    int32_t match = -1;
    for (; end > start; --end) {
      candidate.clear();
      if (start > 0) candidate = "##";
      for (size_t k = start; k < end; ++k) AppendUtf8(chars[k], candidate);
      match = vocab.Find(candidate);
      if (match >= 0) break;
    }
    if (match < 0) {
      ids_out.resize(first_out);
      ids_out.push_back(vocab.special().unk);
      return;
    }
    ids_out.push_back(match);
    start = end;
  }
}

BertTokenizer::BertTokenizer(Vocab vocab, TokenizerOptions options)
    : vocab_(std::move(vocab)), options_(options) {}

BertTokenizer BertTokenizer::FromModelDir(const std::filesystem::path& model_dir) {
  TokenizerOptions options = TokenizerOptions::FromModelDir(model_dir);
  return BertTokenizer(Vocab::Load(model_dir / "vocab.txt"), options);
}

std::vector<int32_t> BertTokenizer::TokenizeToIds(std::string_view text) const {
  std::vector<int32_t> ids;
  for (const std::string& word : BasicTokenize(text, options_)) {
    WordPiece(word, vocab_, options_.max_input_chars_per_word, ids);
  }
  return ids;
}

TokenizedText BertTokenizer::Encode(std::string_view text, int max_length) const {
  if (max_length < 2) ThrowInput("tokenizer: max_length must be at least 2, got {}", max_length);
  std::vector<int32_t> pieces = TokenizeToIds(text);
  TokenizedText out;
  const size_t budget = static_cast<size_t>(max_length) - 2;
  if (pieces.size() > budget) {
    out.num_dropped_pieces = static_cast<int>(pieces.size() - budget);
    pieces.resize(budget);
    log::Warn("text query has {} word pieces, more than the model's {} ({} with [CLS]/[SEP]); "
              "keeping the first {}: \"{}\"",
              budget + out.num_dropped_pieces, budget, max_length, budget, Excerpt(text, 60));
  }
  out.ids.reserve(pieces.size() + 2);
  out.ids.push_back(vocab_.special().cls);
  out.ids.insert(out.ids.end(), pieces.begin(), pieces.end());
  out.ids.push_back(vocab_.special().sep);
  out.tokens.reserve(out.ids.size());
  for (int32_t id : out.ids) out.tokens.push_back(vocab_.Token(id));
  return out;
}

}  // namespace carf::text
