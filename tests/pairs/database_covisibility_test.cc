#include "carf/pairs/database_covisibility.h"

#include <sqlite3.h>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "pairs/test_models.h"
#include "testing/test_util.h"

namespace carf::pairs {
namespace {

namespace fs = std::filesystem;
using colmap::DatabaseImage;
using colmap::TwoViewGeometryRecord;

// Image ids 1, 2, 3, 5 (a, b, c, d). a-b 100 inliers (calibrated), b-c 50
// (uncalibrated); a-c without inliers, c-d degenerate and a-d watermark are
// rejected. c has no keypoints recorded.
std::vector<DatabaseImage> Images() { return {{5, "d.jpg", 1}, {1, "a.jpg", 1}, {2, "b.jpg", 1}, {3, "c.jpg", 1}}; }
std::vector<int> Keypoints() { return {100, 400, 200, 0}; }  // in Images() order
std::vector<TwoViewGeometryRecord> Geometries() {
  return {{1, 2, 100, 2}, {2, 3, 50, 3}, {1, 3, 0, 2}, {3, 5, 40, 1}, {1, 5, 30, 7}};
}

TEST(DatabaseCovisibility, InlierCountsWithKeypointDenominators) {
  const DatabaseCovisibility cov = CovisibilityFromTwoViewGeometries(Images(), Geometries(), Keypoints());
  const CovisibilityGraph& g = cov.graph;
  g.CheckInvariants();
  EXPECT_EQ(g.source, CovisibilitySource::kDatabase);
  ASSERT_EQ(g.views.size(), 4u);
  EXPECT_EQ(g.views[0].name, "a.jpg");  // id order
  EXPECT_EQ(g.views[3].name, "d.jpg");
  EXPECT_EQ(g.views[0].num_points, 400u);
  EXPECT_EQ(g.views[2].num_points, 50u);  // no keypoints: largest inlier count
  EXPECT_EQ(g.pairs, (std::vector<PairCount>{{0, 1, 100}, {1, 2, 50}}));
  EXPECT_EQ(cov.stats.num_geometries, 5u);
  EXPECT_EQ(cov.stats.num_rejected_geometries, 3u);
  EXPECT_EQ(cov.stats.num_views_without_keypoints, 1u);
  EXPECT_DOUBLE_EQ(OverlapMin(100, 400, 200), 0.5);
}

TEST(DatabaseCovisibility, UsableConfigs) {
  EXPECT_FALSE(IsUsableTwoViewConfig(0));
  EXPECT_FALSE(IsUsableTwoViewConfig(1));
  EXPECT_FALSE(IsUsableTwoViewConfig(7));
  for (const int c : {2, 3, 4, 5, 6, 8}) EXPECT_TRUE(IsUsableTwoViewConfig(c));
}

TEST(DatabaseCovisibility, RejectsUnknownImagesAndDuplicates) {
  EXPECT_THROW(CovisibilityFromTwoViewGeometries(Images(), {{1, 9, 10, 2}}, Keypoints()), InputError);
  std::vector<DatabaseImage> dup = Images();
  dup[0].image_id = 1;
  EXPECT_THROW(CovisibilityFromTwoViewGeometries(dup, {}, Keypoints()), InputError);
}

void WriteDatabase(const fs::path& path, bool with_geometries) {
  colmap::Database db(path, colmap::Database::Mode::kReadWrite);
  db.WriteCamera(colmap::Camera::Pinhole(1, 640, 480, 500, 500, 320, 240));
  for (const DatabaseImage& image : Images()) db.WriteImage(image);
  if (with_geometries) {
    for (const TwoViewGeometryRecord& g : Geometries()) db.WriteTwoViewGeometry(g);
  }
}

// COLMAP's keypoints table holds one row per image with `rows` = count.
void WriteKeypointCounts(const fs::path& path) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  const auto images = Images();
  const auto counts = Keypoints();
  for (size_t i = 0; i < images.size(); ++i) {
    if (counts[i] == 0) continue;
    const std::string sql = "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(" +
                            std::to_string(images[i].image_id) + ", " + std::to_string(counts[i]) + ", 6, NULL)";
    ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
  }
  sqlite3_close(db);
}

TEST(DatabaseCovisibility, ReadsADatabaseFile) {
  carf::testing::TempDir dir;
  const fs::path path = dir / "database.db";
  WriteDatabase(path, true);
  WriteKeypointCounts(path);
  const DatabaseCovisibility cov = ComputeDatabaseCovisibility(path);
  EXPECT_EQ(cov.graph.pairs, (std::vector<PairCount>{{0, 1, 100}, {1, 2, 50}}));
  EXPECT_EQ(cov.graph.views[1].num_points, 200u);
  EXPECT_EQ(cov.graph.views[2].num_points, 50u);
}

TEST(DatabaseCovisibility, DatabaseWithoutGeometriesIsRefused) {
  carf::testing::TempDir dir;
  const fs::path path = dir / "database.db";
  WriteDatabase(path, false);
  try {
    ComputeDatabaseCovisibility(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("two-view geometry"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace carf::pairs
