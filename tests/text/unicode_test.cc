#include "carf/text/unicode.h"

#include <gtest/gtest.h>

namespace carf::text {
namespace {

TEST(Utf8Test, RoundTripsAllPlanes) {
  const std::u32string cps = {U'a', 0xE9, 0x4E2D, 0x1F642, 0x10FFFF};
  EXPECT_EQ(DecodeUtf8(EncodeUtf8(cps)), cps);
}

TEST(Utf8Test, InvalidBytesBecomeReplacementCharacters) {
  // stray continuation, truncated 3-byte sequence, overlong '/', encoded surrogate
  EXPECT_EQ(DecodeUtf8("a\x80z"), (std::u32string{U'a', 0xFFFD, U'z'}));
  EXPECT_EQ(DecodeUtf8("a\xe4\xb8"), (std::u32string{U'a', 0xFFFD}));
  EXPECT_EQ(DecodeUtf8("\xc0\xaf"), (std::u32string{0xFFFD}));
  EXPECT_EQ(DecodeUtf8("\xed\xa0\x80"), (std::u32string{0xFFFD}));
  EXPECT_EQ(DecodeUtf8("\xe4\xb8x"), (std::u32string{0xFFFD, U'x'}));
}

TEST(UnicodeTest, CharacterClassesFollowBert) {
  EXPECT_TRUE(IsBertWhitespace(U' '));
  EXPECT_TRUE(IsBertWhitespace(0x00A0));  // no-break space (Zs)
  EXPECT_TRUE(IsBertWhitespace(0x3000));
  EXPECT_FALSE(IsBertWhitespace(0x200B));  // zero-width space is Cf, not Zs
  EXPECT_TRUE(IsBertControl(0x200B));
  EXPECT_TRUE(IsBertControl(0x07));
  EXPECT_FALSE(IsBertControl(U'\t'));
  for (char32_t c : {U'$', U'+', U'^', U'`', U'~', U'!', U'.', char32_t(0x2026), char32_t(0x3001)}) {
    EXPECT_TRUE(IsBertPunctuation(c)) << static_cast<uint32_t>(c);
  }
  EXPECT_FALSE(IsBertPunctuation(U'a'));
  EXPECT_FALSE(IsBertPunctuation(0x1F642));  // emoji: So
  EXPECT_TRUE(IsCjkIdeograph(0x4E2D));
  EXPECT_FALSE(IsCjkIdeograph(0x3042));  // Hiragana
  EXPECT_FALSE(IsCjkIdeograph(0xD55C));  // Hangul
}

TEST(UnicodeTest, LowerCaseIsPerCodePoint) {
  EXPECT_EQ(ToLowerCase(U"ABC\u00C9\u0391\u03A3"), U"abc\u00E9\u03B1\u03C3");  // no final sigma
  EXPECT_EQ(ToLowerCase(U"\u0130"), U"i\u0307");
  EXPECT_EQ(ToLowerCase(U"\u00DF"), U"\u00DF");
  EXPECT_EQ(ToLowerCase(U"\uFF21"), U"\uFF41");  // full-width A
}

TEST(UnicodeTest, NfdDecomposesAndOrdersMarks) {
  EXPECT_EQ(Nfd(U"\u00E9"), U"e\u0301");
  EXPECT_EQ(Nfd(U"\u1E69"), U"s\u0323\u0307");       // recursive decomposition
  EXPECT_EQ(Nfd(U"e\u0301\u0323"), U"e\u0323\u0301");  // ccc 220 before 230
  EXPECT_EQ(Nfd(U"\uD55C"), U"\u1112\u1161\u11AB");    // Hangul LVT
  EXPECT_EQ(Nfd(U"\uAC00"), U"\u1100\u1161");          // Hangul LV
  EXPECT_EQ(Nfd(U"\uFB01"), U"\uFB01");                // compatibility only: unchanged
  EXPECT_TRUE(IsNonspacingMark(0x0301));
  EXPECT_FALSE(IsNonspacingMark(U'e'));
}

}  // namespace
}  // namespace carf::text
