// carf_embed end to end on a tiny model.
#include <gtest/gtest.h>

#include "carf/core/workspace.h"
#include "testing/test_util.h"
#include "text_test_util.h"

namespace carf::text {
namespace {

using namespace carf::text::testing;
using carf::testing::Quote;
using carf::testing::RunCommand;

std::string Embed() {
  const fs::path bin = carf::testing::BinDir() / "carf_embed";
  return Quote(bin);
}

class EmbedAppTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (carf::testing::BinDir().empty() || !fs::exists(carf::testing::BinDir() / "carf_embed")) {
      GTEST_SKIP() << "CARF_BIN_DIR not set (run through ctest)";
    }
    WriteTinyBert(tmp_ / "model");
  }
  carf::testing::TempDir tmp_;
};

TEST_F(EmbedAppTest, PrintsTokensShapeAndNorm) {
  const auto r = RunCommand(Embed() + " --text-model " + Quote(tmp_ / "model") + " --text 'The red chair.'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("[CLS] the red chair . [SEP]"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("token states: 6 x 16"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("norm"), std::string::npos) << r.output;
}

TEST_F(EmbedAppTest, JsonOutputAndEnvironmentOverride) {
  const auto r = RunCommand("CARF_TEXT_MODEL=" + Quote(tmp_ / "model") + " " + Embed() +
                            " --json -q --text a --text 'small lamp'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  ASSERT_EQ(j["queries"].size(), 2u);
  EXPECT_EQ(j["queries"][1]["tokens"], (std::vector<std::string>{"[CLS]", "small", "lamp", "[SEP]"}));
  EXPECT_EQ(j["queries"][1]["shape"], (std::vector<int>{4, 16}));
  EXPECT_GT(j["queries"][1]["sentence_norm"].get<double>(), 0.0);
}

// --states: every token's row; the sentence vector (--values) is their mean.
TEST_F(EmbedAppTest, StatesAreEveryTokensRowAndAverageToTheSentence) {
  const auto r = RunCommand(Embed() + " --text-model " + Quote(tmp_ / "model") + " --json -q --states --values 16 --text 'small lamp'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto q = nlohmann::json::parse(r.output)["queries"][0];
  ASSERT_EQ(q["states"].size(), 4u);  // [CLS] small lamp [SEP]
  for (size_t d = 0; d < 16; ++d) {
    ASSERT_EQ(q["states"][0].size(), 16u);
    double mean = 0;
    for (const auto& row : q["states"]) mean += row[d].get<double>() / 4;
    EXPECT_NEAR(mean, q["values"][d].get<double>(), 1e-5) << d;
  }
}

TEST_F(EmbedAppTest, CachesIntoWorkspaceAndWarnsOnTruncation) {
  { carf::Workspace::Open(tmp_ / "ws", carf::Workspace::Mode::kCreate); }
  const auto r = RunCommand(Embed() + " --text-model " + Quote(tmp_ / "model") + " -w " + Quote(tmp_ / "ws") +
                            " --json --text 'the red chair on the left of the small wooden table near the window'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("keeping the first 10"), std::string::npos) << r.output;  // the warning (stderr)
  const auto json_start = r.output.find("{\n");
  ASSERT_NE(json_start, std::string::npos) << r.output;
  const auto j = nlohmann::json::parse(r.output.substr(json_start));
  const std::string cache_file = j["queries"][0]["cache_file"];
  EXPECT_EQ(fs::path(cache_file).parent_path(), fs::path("text_cache"));
  EXPECT_TRUE(fs::exists(tmp_ / "ws" / cache_file));
  EXPECT_EQ(j["queries"][0]["truncated_pieces"], 4);
}

TEST_F(EmbedAppTest, BadModelExitsTwoWithOneLine) {
  WriteText(tmp_ / "model" / "vocab.txt", "hello\nworld\n");
  auto r = RunCommand(Embed() + " --text-model " + Quote(tmp_ / "model") + " --text hi");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("vocab.txt"), std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;

  r = RunCommand(Embed() + " --text-model " + Quote(tmp_ / "absent") + " --text hi");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = RunCommand(Embed());
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

}  // namespace
}  // namespace carf::text
