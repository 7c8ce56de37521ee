// End-to-end tests of carf_mine_pairs on small workspaces.
#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "carf/colmap/database.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/pairs/mine_pairs_stage.h"
#include "carf/pairs/pairs_io.h"
#include "pairs/test_models.h"
#include "testing/test_util.h"

namespace carf::pairs {
namespace {

using carf::testing::BinDir;
using carf::testing::Quote;
using carf::testing::RunCommand;
using carf::testing::TempDir;
using testing::MakeModel;

// Images 1..5: 1-2 share 6 of 8/10 points (0.75), 2-3 share 3 of 10/6 (0.5),
// 3-4 share 1 of 6/4 (0.25), 5 observes nothing.
colmap::Reconstruction AppModel() {
  std::vector<std::vector<colmap::image_t>> tracks;
  for (int i = 0; i < 6; ++i) tracks.push_back({1, 2});
  for (int i = 0; i < 2; ++i) tracks.push_back({1});
  for (int i = 0; i < 3; ++i) tracks.push_back({2, 3});
  for (int i = 0; i < 1; ++i) tracks.push_back({2});
  tracks.push_back({3, 4});
  for (int i = 0; i < 2; ++i) tracks.push_back({3});
  for (int i = 0; i < 3; ++i) tracks.push_back({4});
  return MakeModel({1, 2, 3, 4, 5}, tracks);
}

class MinePairsApp : public ::testing::Test {
 protected:
  void SetUp() override {
    if (BinDir().empty() || !fs::exists(BinDir() / "carf_mine_pairs")) GTEST_SKIP() << "CARF_BIN_DIR not set";
    Workspace::Open(ws_, Workspace::Mode::kCreate);  // creates workspace.json; lock released
  }

  carf::testing::CommandResult Mine(const std::string& flags) {
    return RunCommand(Quote(BinDir() / "carf_mine_pairs") + " --workspace " + Quote(ws_) + " " + flags);
  }

  std::vector<PairRow> ReadPairs() {
    std::ifstream in(ws_ / "pairs" / "pairs.tsv");
    return ReadPairsTsv(in);
  }

  static int NumLines(const std::string& s) {
    return static_cast<int>(std::count(s.begin(), s.end(), '\n')) + (s.empty() || s.back() == '\n' ? 0 : 1);
  }

  void WriteModel(const fs::path& relative, const colmap::Reconstruction& rec,
                  colmap::ModelFormat format = colmap::ModelFormat::kBinary) {
    colmap::WriteReconstruction(rec, ws_ / relative, format);
  }

  void WriteDatabase() {
    fs::create_directories(ws_ / "colmap");
    colmap::Database db(ws_ / "colmap" / "database.db", colmap::Database::Mode::kReadWrite);
    db.WriteCamera(colmap::Camera::Pinhole(1, 64, 48, 50, 50, 32, 24));
    for (colmap::image_t id = 1; id <= 3; ++id) db.WriteImage({id, "view_" + std::to_string(id) + ".png", 1});
    db.WriteTwoViewGeometry({1, 2, 80, 2});
    db.WriteTwoViewGeometry({2, 3, 20, 2});
  }

  TempDir dir_;
  fs::path ws_ = dir_ / "ws";
};

TEST_F(MinePairsApp, MinesSparseModelAndReportsUnpairedViews) {
  WriteModel("colmap/sparse/0", AppModel());
  const auto r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<PairRow> rows = ReadPairs();
  ASSERT_EQ(rows.size(), 2u) << r.output;
  EXPECT_EQ(rows[0].view_a, "view_1.png");
  EXPECT_EQ(rows[0].view_b, "view_2.png");
  EXPECT_DOUBLE_EQ(rows[0].overlap, 0.75);
  EXPECT_EQ(rows[0].shared_points, 6u);
  EXPECT_DOUBLE_EQ(rows[0].jaccard, 6.0 / 12.0);
  EXPECT_EQ(rows[1].view_a, "view_2.png");
  EXPECT_DOUBLE_EQ(rows[1].overlap, 0.5);

  // The summary names the views without partner and why.
  EXPECT_NE(r.output.find("pairs kept      2"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("views without a partner: 2 of 5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("view_4.png  below_threshold (best overlap 0.250)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("view_5.png  no_observations"), std::string::npos) << r.output;
  EXPECT_EQ(ReadFile(ws_ / "pairs" / "unpaired.tsv"),
            "view\treason\tnum_points\tbest_overlap\n"
            "view_4.png\tbelow_threshold\t4\t0.25\n"
            "view_5.png\tno_observations\t0\t0\n");

  const auto manifest = nlohmann::json::parse(ReadFile(ws_ / "workspace.json"));
  const Workspace ws = Workspace::Open(ws_, Workspace::Mode::kReadOnly);
  const StageRecord rec = ws.Stage(kPairsStageName);
  EXPECT_EQ(rec.status, StageStatus::kDone);
  EXPECT_EQ(rec.results["num_pairs"], 2);
  EXPECT_EQ(rec.results["views_without_partner"]["no_observations"], 1);
  EXPECT_EQ(rec.flags["min_overlap"], 0.3);
}

TEST_F(MinePairsApp, ThresholdMetricAndPartnerFlags) {
  WriteModel("colmap/sparse/0", AppModel());
  auto r = Mine("--min-overlap 0.2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(ReadPairs().size(), 3u);
  r = Mine("--min-overlap 0.2 --max-partners 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::map<std::string, int> partners;
  for (const PairRow& row : ReadPairs()) ++partners[row.view_a], ++partners[row.view_b];
  for (const auto& [name, n] : partners) EXPECT_LE(n, 1) << name;
  EXPECT_EQ(partners.size(), 4u);  // 1-2 then 3-4 (2 is full)
  r = Mine("--metric jaccard --min-overlap 0.4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = ReadPairs();
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_DOUBLE_EQ(rows[0].overlap, rows[0].jaccard);
}

TEST_F(MinePairsApp, PrefersUndistortedModel) {
  WriteModel("colmap/sparse/0", AppModel());
  WriteModel("colmap/undistorted/sparse", MakeModel({1, 2, 3, 4, 5}, {{4, 5}, {4, 5}}), colmap::ModelFormat::kText);
  const auto r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = ReadPairs();
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].view_a, "view_4.png");
  EXPECT_NE(r.output.find("undistorted"), std::string::npos) << r.output;
  // --model overrides the choice.
  const auto r2 = Mine("--model " + Quote(ws_ / "colmap" / "sparse" / "0"));
  ASSERT_EQ(r2.exit_code, 0) << r2.output;
  EXPECT_EQ(ReadPairs().size(), 2u);
}

TEST_F(MinePairsApp, UpToDateRunIsSkippedUnlessForced) {
  WriteModel("colmap/sparse/0", AppModel());
  // --check says what a run would do and changes nothing (what carf_pipeline plans with).
  auto c = Mine("--check");
  EXPECT_EQ(c.exit_code, 3) << c.output;
  EXPECT_EQ(c.output, "pairs: would run: never run\n");
  EXPECT_FALSE(fs::exists(ws_ / "pairs"));
  ASSERT_EQ(Mine("").exit_code, 0);
  c = Mine("--check");
  EXPECT_EQ(c.exit_code, 0) << c.output;
  EXPECT_EQ(c.output, "pairs: up to date\n");
  c = Mine("--check --min-overlap 0.5");
  EXPECT_EQ(c.exit_code, 3) << c.output;
  EXPECT_NE(c.output.find("pairs: would run: flags changed: min_overlap"), std::string::npos) << c.output;
  c = Mine("--check --force");
  EXPECT_EQ(c.output, "pairs: would run: forced (--force)\n");
  auto r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("up to date"), std::string::npos) << r.output;
  r = Mine("--force");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("pairs kept"), std::string::npos) << r.output;
  r = Mine("--min-overlap 0.5");  // other flags: recomputed
  EXPECT_NE(r.output.find("pairs kept"), std::string::npos) << r.output;
}

TEST_F(MinePairsApp, FallsBackToDatabase) {
  WriteDatabase();
  const auto r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("database"), std::string::npos) << r.output;
  const auto rows = ReadPairs();
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].shared_points, 80u);
  EXPECT_DOUBLE_EQ(rows[1].overlap, 1.0);  // no keypoints: largest inlier count as denominator
}

TEST_F(MinePairsApp, ModelWithoutPointsFallsBackOrFails) {
  WriteModel("colmap/sparse/0", MakeModel({1, 2, 3}, {}));
  auto r = Mine("");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(NumLines(r.output), 1) << r.output;
  EXPECT_NE(r.output.find("no 3D points"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(ws_ / "pairs" / "pairs.tsv"));

  WriteDatabase();
  r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("no 3D points"), std::string::npos) << r.output;  // the warning
  EXPECT_EQ(ReadPairs().size(), 2u);
}

TEST_F(MinePairsApp, BadFlagsAreOneLineExitTwo) {
  WriteModel("colmap/sparse/0", AppModel());
  for (const std::string flags : {"--min-overlap 0", "--min-overlap 1.5", "--min-overlap -0.2",
                                  "--max-partners -1", "--metric iou", "--min-overlap abc"}) {
    const auto r = Mine(flags);
    EXPECT_EQ(r.exit_code, 2) << flags << ": " << r.output;
    EXPECT_EQ(NumLines(r.output), 1) << flags << ": " << r.output;
  }
  const auto r = Mine("--min-overlap 1.5");
  EXPECT_NE(r.output.find("--min-overlap must be in (0, 1]"), std::string::npos) << r.output;
  EXPECT_TRUE(Mine("--min-overlap 1").exit_code == 0);
}

TEST_F(MinePairsApp, DepthMetricIsNotAvailableYet) {
  WriteModel("colmap/sparse/0", AppModel());
  const auto r = Mine("--metric depth");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(NumLines(r.output), 1) << r.output;
  EXPECT_NE(r.output.find(kDepthMetricUnavailable), std::string::npos) << r.output;
}

TEST_F(MinePairsApp, MissingInputsExitTwo) {
  auto r = Mine("");  // workspace without colmap/
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("no sparse model"), std::string::npos) << r.output;
  r = RunCommand(Quote(BinDir() / "carf_mine_pairs") + " --workspace " + Quote(dir_ / "nope"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = Mine("--model " + Quote(dir_ / "nope"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST_F(MinePairsApp, ModelConvertedByColmap) {
  if (RunCommand("colmap help").exit_code != 0) GTEST_SKIP() << "colmap not installed";
  WriteModel("txt", AppModel(), colmap::ModelFormat::kText);
  fs::create_directories(ws_ / "colmap" / "sparse" / "0");
  const auto c = RunCommand("QT_QPA_PLATFORM=offscreen colmap model_converter --input_path " + Quote(ws_ / "txt") +
                            " --output_path " + Quote(ws_ / "colmap" / "sparse" / "0") + " --output_type BIN");
  ASSERT_EQ(c.exit_code, 0) << c.output;
  fs::remove_all(ws_ / "txt");
  const auto r = Mine("");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = ReadPairs();
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[0].overlap, 0.75);
  EXPECT_DOUBLE_EQ(rows[1].overlap, 0.5);
}

}  // namespace
}  // namespace carf::pairs
