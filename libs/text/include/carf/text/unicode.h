// UTF-8 and the Unicode properties the BERT tokenizer needs.
//
// The reference tokenizer (BERT's BasicTokenizer) is written against Python's
// str.lower() and unicodedata; these functions reproduce those definitions
// from generated tables (Unicode version: UnicodeVersion()).
#pragma once

#include <string>
#include <string_view>

namespace carf::text {

// Decodes UTF-8. Invalid or truncated sequences, overlong forms and encoded
// surrogates each become U+FFFD (which the tokenizer then drops, as it drops
// U+FFFD in valid input), so any byte string tokenizes without throwing.
std::u32string DecodeUtf8(std::string_view utf8);

void AppendUtf8(char32_t code_point, std::string& out);
std::string EncodeUtf8(std::u32string_view code_points);

// BERT's whitespace: space, \t, \n, \r and general category Zs.
bool IsBertWhitespace(char32_t c);
// BERT's control characters: categories Cc and Cf, except \t, \n, \r.
bool IsBertControl(char32_t c);
// BERT's punctuation: every category P* plus all non-alphanumeric printable
// ASCII ($, +, <, =, >, ^, `, |, ~ included).
bool IsBertPunctuation(char32_t c);
// The CJK Unified Ideograph blocks that BERT splits into single characters
// (not Hiragana, Katakana or Hangul).
bool IsCjkIdeograph(char32_t c);
// General category Mn (what accent stripping removes after NFD).
bool IsNonspacingMark(char32_t c);

// Lower-cases one code point at a time with Python's str.lower() mapping
// (U+0130 becomes "i" + U+0307). Per code point, hence no final-sigma rule:
// the reference tokenizers (Hugging Face's slow and fast BERT tokenizers)
// lower-case that way, and the models were trained on their output.
std::u32string ToLowerCase(std::u32string_view text);

// Unicode canonical decomposition (NFD): full decomposition, algorithmic
// Hangul, canonical ordering of combining marks.
std::u32string Nfd(std::u32string_view text);

const char* UnicodeVersion();

}  // namespace carf::text
