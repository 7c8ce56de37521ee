#include "carf/text/unicode.h"

#include <algorithm>

#include "unicode_tables.h"

namespace carf::text {

namespace ut = unicode_tables;

namespace {

constexpr char32_t kReplacement = 0xFFFD;

bool InRanges(const ut::CodePointRange* ranges, size_t size, char32_t c) {
  const ut::CodePointRange* end = ranges + size;
  const ut::CodePointRange* it = std::upper_bound(
      ranges, end, c, [](char32_t v, const ut::CodePointRange& r) { return v < r.first; });
  if (it == ranges) return false;
  --it;
  return c <= it->last;
}

uint8_t CombiningClass(char32_t c) {
  const ut::CombiningClassRange* begin = ut::kCombiningClass;
  const ut::CombiningClassRange* end = begin + ut::kCombiningClassSize;
  const ut::CombiningClassRange* it = std::upper_bound(
      begin, end, c, [](char32_t v, const ut::CombiningClassRange& r) { return v < r.first; });
  if (it == begin) return 0;
  --it;
  return c <= it->last ? it->combining_class : 0;
}

char32_t SimpleLower(char32_t c) {
  if (c < 0x80) return (c >= 'A' && c <= 'Z') ? c + 32 : c;
  const ut::CodePointMapping* begin = ut::kLowerCase;
  const ut::CodePointMapping* end = begin + ut::kLowerCaseSize;
  const ut::CodePointMapping* it = std::lower_bound(
      begin, end, c, [](const ut::CodePointMapping& m, char32_t v) { return m.from < v; });
  return (it != end && it->from == c) ? it->to : c;
}

void AppendDecomposition(char32_t c, std::u32string& out) {
  // Hangul syllables: S = L V T, decomposed arithmetically (Unicode ch. 3.12).
  constexpr char32_t kSBase = 0xAC00, kLBase = 0x1100, kVBase = 0x1161, kTBase = 0x11A7;
  constexpr char32_t kVCount = 21, kTCount = 28, kNCount = kVCount * kTCount, kSCount = 11172;
  if (c >= kSBase && c < kSBase + kSCount) {
    const char32_t s = c - kSBase;
    out.push_back(kLBase + s / kNCount);
    out.push_back(kVBase + (s % kNCount) / kTCount);
    if (s % kTCount != 0) out.push_back(kTBase + s % kTCount);
    return;
  }
  const ut::Decomposition* begin = ut::kDecomposition;
  const ut::Decomposition* end = begin + ut::kDecompositionSize;
  const ut::Decomposition* it = std::lower_bound(
      begin, end, c, [](const ut::Decomposition& d, char32_t v) { return d.code_point < v; });
  if (it != end && it->code_point == c) {
    out.append(ut::kDecompositionData + it->offset, it->length);
  } else {
    out.push_back(c);
  }
}

}  // namespace

std::u32string DecodeUtf8(std::string_view s) {
  std::u32string out;
  out.reserve(s.size());
  size_t i = 0;
  const size_t n = s.size();
  while (i < n) {
    const auto b0 = static_cast<unsigned char>(s[i]);
    if (b0 < 0x80) {
      out.push_back(b0);
      ++i;
      continue;
    }
    int extra = 0;
    char32_t cp = 0;
    char32_t min_value = 0;
    if ((b0 & 0xE0) == 0xC0) {
      extra = 1, cp = b0 & 0x1F, min_value = 0x80;
    } else if ((b0 & 0xF0) == 0xE0) {
      extra = 2, cp = b0 & 0x0F, min_value = 0x800;
    } else if ((b0 & 0xF8) == 0xF0) {
      extra = 3, cp = b0 & 0x07, min_value = 0x10000;
    } else {
      out.push_back(kReplacement);  // stray continuation byte or invalid lead
      ++i;
      continue;
    }
    size_t k = 1;
    for (; k <= static_cast<size_t>(extra) && i + k < n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if ((b & 0xC0) != 0x80) break;
      cp = (cp << 6) | (b & 0x3F);
    }
    if (k != static_cast<size_t>(extra) + 1) {
      out.push_back(kReplacement);  // truncated sequence: resync at the next byte
      i += k;
      continue;
    }
    if (cp < min_value || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) cp = kReplacement;
    out.push_back(cp);
    i += k;
  }
  return out;
}

void AppendUtf8(char32_t c, std::string& out) {
  if (c < 0x80) {
    out.push_back(static_cast<char>(c));
  } else if (c < 0x800) {
    out.push_back(static_cast<char>(0xC0 | (c >> 6)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else if (c < 0x10000) {
    out.push_back(static_cast<char>(0xE0 | (c >> 12)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  } else {
    out.push_back(static_cast<char>(0xF0 | (c >> 18)));
    out.push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
    out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
  }
}

std::string EncodeUtf8(std::u32string_view code_points) {
  std::string out;
  out.reserve(code_points.size());
  for (char32_t c : code_points) AppendUtf8(c, out);
  return out;
}

bool IsBertWhitespace(char32_t c) {
  if (c == ' ' || c == '\t' || c == '\n' || c == '\r') return true;
  return InRanges(ut::kSpaceSeparator, ut::kSpaceSeparatorSize, c);
}

bool IsBertControl(char32_t c) {
  if (c == '\t' || c == '\n' || c == '\r') return false;
  return InRanges(ut::kControlOrFormat, ut::kControlOrFormatSize, c);
}

bool IsBertPunctuation(char32_t c) {
  if ((c >= 33 && c <= 47) || (c >= 58 && c <= 64) || (c >= 91 && c <= 96) ||
      (c >= 123 && c <= 126)) {
    return true;
  }
  return InRanges(ut::kPunctuation, ut::kPunctuationSize, c);
}

bool IsCjkIdeograph(char32_t c) {
  return (c >= 0x4E00 && c <= 0x9FFF) || (c >= 0x3400 && c <= 0x4DBF) ||
         (c >= 0x20000 && c <= 0x2A6DF) || (c >= 0x2A700 && c <= 0x2B73F) ||
         (c >= 0x2B740 && c <= 0x2B81F) || (c >= 0x2B820 && c <= 0x2CEAF) ||
         (c >= 0xF900 && c <= 0xFAFF) || (c >= 0x2F800 && c <= 0x2FA1F);
}

bool IsNonspacingMark(char32_t c) {
  return c >= 0x300 && InRanges(ut::kNonspacingMark, ut::kNonspacingMarkSize, c);
}

std::u32string ToLowerCase(std::u32string_view text) {
  std::u32string out;
  out.reserve(text.size());
  for (char32_t c : text) {
    if (c == 0x130) {
      out.push_back('i');
      out.push_back(0x307);
    } else {
      out.push_back(SimpleLower(c));
    }
  }
  return out;
}

std::u32string Nfd(std::u32string_view text) {
  std::u32string out;
  out.reserve(text.size() + text.size() / 4);
  for (char32_t c : text) {
    if (c < 0xC0) {
      out.push_back(c);
    } else {
      AppendDecomposition(c, out);
    }
  }
  // Canonical ordering: a stable sort of each run of non-starters by class.
  size_t i = 0;
  while (i < out.size()) {
    if (CombiningClass(out[i]) == 0) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < out.size() && CombiningClass(out[j]) != 0) ++j;
    if (j - i > 1) {
      std::stable_sort(out.begin() + i, out.begin() + j, [](char32_t a, char32_t b) {
        return CombiningClass(a) < CombiningClass(b);
      });
    }
    i = j;
  }
  return out;
}

const char* UnicodeVersion() { return ut::kUnicodeVersion; }

}  // namespace carf::text
