// BERT's tokenizer: BasicTokenizer (clean, CJK split, lower-case, strip
// accents, split punctuation) followed by greedy longest-match-first
// WordPiece with "##" continuations.
//
// Reference behaviour: the original BERT tokenization and Hugging Face's
// (slow, Python) BertTokenizer, with these deliberate differences:
//   - text that spells a special token ("[CLS]") is tokenized as plain text, so
//     user input can never inject special tokens;
//   - no NFC step before lower-casing (irrelevant with accent stripping, which
//     decomposes to NFD anyway; cased vocabularies may differ on decomposed input).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "carf/text/vocab.h"

namespace carf::text {

struct TokenizerOptions {
  bool lower_case = true;              // do_lower_case
  bool strip_accents = true;           // NFD and drop Mn; uncased default (lower_case implies it unless
                                       // tokenizer_config.json says "strip_accents": false)
  bool tokenize_chinese_chars = true;  // put spaces around CJK ideographs
  int max_input_chars_per_word = 100;  // longer words become [UNK]

  // Reads tokenizer_config.json (do_lower_case, strip_accents,
  // tokenize_chinese_chars) when it exists; defaults otherwise.
  static TokenizerOptions FromModelDir(const std::filesystem::path& model_dir);
};

// The BasicTokenizer stage: words and punctuation marks as UTF-8 strings.
std::vector<std::string> BasicTokenize(std::string_view text, const TokenizerOptions& options);

// WordPiece of one basic token: its pieces' ids, or {[UNK]} when the word is
// longer than max_input_chars or cannot be covered by vocabulary pieces.
void WordPiece(std::string_view word, const Vocab& vocab, int max_input_chars,
               std::vector<int32_t>& ids_out);

// A tokenized query: [CLS] pieces... [SEP].
struct TokenizedText {
  std::vector<int32_t> ids;
  std::vector<std::string> tokens;  // vocabulary strings of `ids`
  int num_dropped_pieces = 0;       // word pieces cut by truncation
  bool truncated() const { return num_dropped_pieces > 0; }
};

class BertTokenizer {
 public:
  BertTokenizer(Vocab vocab, TokenizerOptions options);

  // Loads vocab.txt (+ tokenizer_config.json when present) from a model folder.
  static BertTokenizer FromModelDir(const std::filesystem::path& model_dir);

  // Word-piece ids of `text` without special tokens.
  std::vector<int32_t> TokenizeToIds(std::string_view text) const;

  // [CLS] pieces [SEP], keeping at most `max_length` ids in total (>= 2):
  // excess pieces are dropped from the end and a warning is logged.
  TokenizedText Encode(std::string_view text, int max_length) const;

  const Vocab& vocab() const { return vocab_; }
  const TokenizerOptions& options() const { return options_; }

 private:
  Vocab vocab_;
  TokenizerOptions options_;
};

}  // namespace carf::text
