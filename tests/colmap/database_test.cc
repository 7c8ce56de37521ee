#include "carf/colmap/database.h"

#include <gtest/gtest.h>

#include "carf/colmap/colmap_cli.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf::colmap {
namespace {

TEST(Database, PairIdsFollowColmap) {
  EXPECT_EQ(PairIdFromImageIds(1, 2), 2147483647ull + 2);
  EXPECT_EQ(PairIdFromImageIds(2, 1), PairIdFromImageIds(1, 2));
  image_t a = 0, b = 0;
  ImageIdsFromPairId(PairIdFromImageIds(17, 5), &a, &b);
  EXPECT_EQ(a, 5u);
  EXPECT_EQ(b, 17u);
}

void WriteSample(Database& db) {
  Camera c = Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  db.WriteCamera(c);
  c.camera_id = 2;
  c.model_id = CameraModelId::kSimpleRadial;
  c.params = {400, 320, 240, 0.01};
  db.WriteCamera(c);
  db.WriteImage({1, "a.jpg", 1});
  db.WriteImage({2, "b.jpg", 2});
  db.WriteImage({3, "c.jpg", 2});
  db.WriteTwoViewGeometry({1, 2, 120, 2});
  db.WriteTwoViewGeometry({3, 2, 40, 3});  // given out of order on purpose
}

void ExpectSample(const Database& db) {
  const auto cams = db.ReadCameras();
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[1].model_id, CameraModelId::kSimpleRadial);
  EXPECT_DOUBLE_EQ(cams[1].params[3], 0.01);
  const auto images = db.ReadImages();
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images[2].name, "c.jpg");
  EXPECT_EQ(images[2].camera_id, 2u);
  const auto tvg = db.ReadTwoViewGeometries();
  ASSERT_EQ(tvg.size(), 2u);
  EXPECT_EQ(tvg[0].image_id1, 1u);
  EXPECT_EQ(tvg[0].image_id2, 2u);
  EXPECT_EQ(tvg[0].num_inliers, 120);
  EXPECT_EQ(tvg[1].image_id1, 2u);
  EXPECT_EQ(tvg[1].image_id2, 3u);
  EXPECT_EQ(tvg[1].num_inliers, 40);
  EXPECT_EQ(tvg[1].config, 3);
}

TEST(Database, WriteThenReadOwnSchema) {
  carf::testing::TempDir tmp;
  {
    Database db(tmp / "d.db", Database::Mode::kReadWrite);
    WriteSample(db);
  }
  ExpectSample(Database(tmp / "d.db", Database::Mode::kReadOnly));
}

TEST(Database, WorksOnSchemaCreatedByColmap) {
  carf::testing::TempDir tmp;
  try {
    ColmapCli().RunChecked("database_creator", {"--database_path", (tmp / "c.db").string()});
  } catch (const Error&) {
    GTEST_SKIP() << "colmap not installed";
  }
  {
    Database db(tmp / "c.db", Database::Mode::kReadWrite);
    EXPECT_EQ(db.NumRows("images"), 0);
    WriteSample(db);
  }
  ExpectSample(Database(tmp / "c.db", Database::Mode::kReadOnly));
}

TEST(Database, MissingOrForeignFilesAreInputErrors) {
  carf::testing::TempDir tmp;
  EXPECT_THROW(Database(tmp / "none.db", Database::Mode::kReadOnly), InputError);
  WriteFileAtomic(tmp / "junk.db", std::string(4096, 'x'));
  EXPECT_THROW(Database(tmp / "junk.db", Database::Mode::kReadOnly), InputError);
}

}  // namespace
}  // namespace carf::colmap
