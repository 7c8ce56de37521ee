#include "carf/colmap/colmap_cli.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"

namespace carf::colmap {
namespace {

TEST(ColmapCli, ParsesProgressLines) {
  int done = 0, total = 0;
  EXPECT_TRUE(ParseColmapProgress("Processed file [3/11]", &done, &total));
  EXPECT_EQ(done, 3);
  EXPECT_EQ(total, 11);
  EXPECT_TRUE(ParseColmapProgress("Matching block [2/3, 1/3] in 0.512s", &done, &total));
  EXPECT_EQ(done, 4);
  EXPECT_EQ(total, 9);
  EXPECT_TRUE(ParseColmapProgress("Undistorting image [5/19]", &done, &total));
  EXPECT_EQ(done, 5);
  EXPECT_TRUE(ParseColmapProgress("Matching image [7/20]", &done, &total));
  EXPECT_EQ(total, 20);
  EXPECT_FALSE(ParseColmapProgress("Registering image #4 (5)", &done, &total));
  EXPECT_FALSE(ParseColmapProgress("", &done, &total));
}

TEST(ColmapCli, MissingBinaryIsAClearError) {
  ColmapCli cli("/nonexistent/colmap");
  try {
    cli.Version();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos);
  }
}

TEST(ColmapCli, RunsRealColmapAndReportsFailures) {
  ColmapCli cli;
  std::string version;
  try {
    version = cli.Version();
  } catch (const Error&) {
    GTEST_SKIP() << "colmap not installed";
  }
  EXPECT_NE(version.find("COLMAP"), std::string::npos);
  const auto result = cli.Run("model_converter", {"--input_path", "/nonexistent", "--output_path", "/tmp/x",
                                                  "--output_type", "TXT"});
  EXPECT_NE(result.exit_code, 0);
  EXPECT_THROW(cli.RunChecked("no_such_command", {}), Error);
}

}  // namespace
}  // namespace carf::colmap
