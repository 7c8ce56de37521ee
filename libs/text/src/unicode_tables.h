// Unicode property tables used by the BERT tokenizer, generated from Python's
// unicodedata by libs/text/tools/gen_unicode_tables.py (unicode_tables.cc).
// Every range table is sorted by `first` and non-overlapping, so lookups are
// binary searches.
#pragma once

#include <cstddef>
#include <cstdint>

namespace carf::text::unicode_tables {

struct CodePointRange {
  char32_t first;
  char32_t last;  // inclusive
};

struct CodePointMapping {
  char32_t from;
  char32_t to;
};

// NFD of `code_point` is kDecompositionData[offset, offset + length).
struct Decomposition {
  char32_t code_point;
  uint32_t offset;
  uint32_t length;
};

struct CombiningClassRange {
  char32_t first;
  char32_t last;  // inclusive
  uint8_t combining_class;
};

extern const char kUnicodeVersion[];

extern const CodePointRange kPunctuation[];      // general category P*
extern const size_t kPunctuationSize;
extern const CodePointRange kSpaceSeparator[];   // Zs
extern const size_t kSpaceSeparatorSize;
extern const CodePointRange kControlOrFormat[];  // Cc, Cf
extern const size_t kControlOrFormatSize;
extern const CodePointRange kNonspacingMark[];   // Mn
extern const size_t kNonspacingMarkSize;

extern const CodePointMapping kLowerCase[];  // simple lower-case mapping, sorted by `from`
extern const size_t kLowerCaseSize;

extern const char32_t kDecompositionData[];
extern const Decomposition kDecomposition[];  // sorted by code_point
extern const size_t kDecompositionSize;

extern const CombiningClassRange kCombiningClass[];  // non-zero classes only
extern const size_t kCombiningClassSize;

}  // namespace carf::text::unicode_tables
