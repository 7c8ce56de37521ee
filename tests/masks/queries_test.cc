#include "carf/masks/queries.h"

#include <sstream>

#include <gtest/gtest.h>

#include "carf/core/error.h"

namespace carf::masks {
namespace {

QuerySet Parse(const std::string& text) {
  std::istringstream in(text);
  return ParseQueriesText(in, "queries.txt");
}

std::string ErrorOf(const std::string& text) {
  try {
    Parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Queries, ParsesIdsTextObjectsCommentsAndBlankLines) {
  const QuerySet q = Parse("\xEF\xBB\xBF# header\n\nq000\tthe red ball\tobj00\r\nq001\tthe ball\t\n  # indented comment\n"
                           "x-1.a\tcaf\xC3\xA9 mug\tobj01\n");
  ASSERT_EQ(q.size(), 3u);
  EXPECT_EQ(q.queries()[0].id, "q000");
  EXPECT_EQ(q.queries()[0].text, "the red ball");
  EXPECT_EQ(q.queries()[0].object.value(), "obj00");
  EXPECT_FALSE(q.queries()[1].object.has_value());
  EXPECT_EQ(q.queries()[2].text, "caf\xC3\xA9 mug");
  EXPECT_EQ(q.Find("x-1.a")->object.value(), "obj01");
  EXPECT_EQ(q.FindByText("  THE RED BALL "), &q.queries()[0]);
}

TEST(Queries, PlainLinesGetGeneratedIds) {
  const QuerySet q = Parse("the red ball\n# c\nthe blue cube\n");
  ASSERT_EQ(q.size(), 2u);
  EXPECT_EQ(q.queries()[0].id, "q000");
  EXPECT_EQ(q.queries()[1].id, "q001");
  EXPECT_EQ(q.queries()[1].text, "the blue cube");
}

TEST(Queries, BadInputNamesFileAndLine) {
  EXPECT_EQ(ErrorOf("a\tx\nb\ty\na\tz\n"), "queries.txt:3: duplicate query id 'a'");
  EXPECT_EQ(ErrorOf("q0\t  \n"), "queries.txt:1: query 'q0' has an empty text");
  EXPECT_EQ(ErrorOf("bad id\ttext\n"), "queries.txt:1: invalid query id 'bad id' (use letters, digits, '_', '-', '.')");
  EXPECT_EQ(ErrorOf("../x\ttext\n"), "queries.txt:1: invalid query id '../x' (use letters, digits, '_', '-', '.')");
  EXPECT_EQ(ErrorOf("q\ta\tb\tc\n"), "queries.txt:1: expected id<TAB>text[<TAB>object], found 4 columns");
  EXPECT_EQ(ErrorOf("q\t\xC3(\n"), "queries.txt:1: not valid UTF-8");
  EXPECT_EQ(ErrorOf("# only comments\n\n"), "queries.txt: no queries (only comments or blank lines)");
  // A generated id that collides with an explicit one.
  EXPECT_EQ(ErrorOf("q001\tfirst\nsecond\n"), "queries.txt:2: duplicate query id 'q001'");
}

TEST(Queries, Utf8Validation) {
  EXPECT_TRUE(IsValidUtf8("plain"));
  EXPECT_TRUE(IsValidUtf8("\xE2\x82\xAC \xF0\x9F\x98\x80"));
  EXPECT_FALSE(IsValidUtf8("\xC0\xAF"));          // overlong
  EXPECT_FALSE(IsValidUtf8("\xED\xA0\x80"));      // surrogate
  EXPECT_FALSE(IsValidUtf8("\xE2\x82"));          // truncated
}

TEST(Queries, JsonRoundTrip) {
  const QuerySet q = Parse("q000\tthe red ball\tobj00\nq001\tthe cube\n");
  const nlohmann::json j = q.ToJson();
  EXPECT_EQ(j["format"], "carf-queries");
  EXPECT_TRUE(j["queries"][1]["object"].is_null());
  EXPECT_TRUE(j["queries"][0].contains("token_ids"));
  const QuerySet back = ParseQueriesJson(j, "queries.json");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back.queries()[0].object.value(), "obj00");
  EXPECT_THROW(ParseQueriesJson(nlohmann::json::object(), "queries.json"), InputError);
}

}  // namespace
}  // namespace carf::masks
