#include "carf/pairs/model_covisibility.h"

#include <cstdlib>

#include <gtest/gtest.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/pairs/synthetic_tracks.h"
#include "pairs/test_models.h"
#include "testing/test_util.h"

namespace carf::pairs {
namespace {

namespace fs = std::filesystem;
using testing::MakeModel;
using testing::SharedOf;

// Images 10, 20, 30, 40, 50 (views 0..4); image 50 observes nothing.
//   P_10 = {1..6}, P_20 = {1..4, 7, 8}, P_30 = {5, 6, 7, 9}, P_40 = {9, 10}
colmap::Reconstruction CraftedModel() {
  return MakeModel({10, 20, 30, 40, 50},
                   {{10, 20}, {10, 20}, {20, 10, 20}, {10, 20}, {10, 30}, {30, 10}, {20, 30}, {20}, {30, 40}, {40}});
}

void ExpectCraftedGraph(const CovisibilityGraph& g) {
  g.CheckInvariants();
  ASSERT_EQ(g.views.size(), 5u);
  EXPECT_EQ(g.views[0].image_id, 10u);
  EXPECT_EQ(g.views[0].name, "view_10.png");
  EXPECT_EQ(g.views[0].num_points, 6u);
  EXPECT_EQ(g.views[1].num_points, 6u);
  EXPECT_EQ(g.views[2].num_points, 4u);
  EXPECT_EQ(g.views[3].num_points, 2u);
  EXPECT_EQ(g.views[4].num_points, 0u);
  EXPECT_EQ(g.pairs, (std::vector<PairCount>{{0, 1, 4}, {0, 2, 2}, {1, 2, 1}, {2, 3, 1}}));
  // overlap_min(10, 20) = 4/6; (10, 30) = 2/4; (30, 40) = 1/2.
  EXPECT_DOUBLE_EQ(OverlapMin(SharedOf(g, 0, 1), 6, 6), 4.0 / 6.0);
  EXPECT_DOUBLE_EQ(OverlapMin(SharedOf(g, 2, 0), 4, 6), 0.5);
}

TEST(ModelCovisibility, CraftedModel) {
  const colmap::Reconstruction rec = CraftedModel();
  const ModelCovisibility cov = ComputeModelCovisibility(rec);
  ExpectCraftedGraph(cov.graph);
  EXPECT_EQ(cov.stats.duplicate_observations, 1u);
  EXPECT_EQ(cov.stats.single_view_tracks, 2u);
}

TEST(ModelCovisibility, SparseImageIdsUseTheHashPath) {
  const colmap::Reconstruction rec = MakeModel({3, 7, 4000000}, {{3, 7}, {7, 4000000}, {3, 7, 4000000}});
  const ModelCovisibility cov = ComputeModelCovisibility(rec);
  EXPECT_EQ(cov.graph.views[2].image_id, 4000000u);
  EXPECT_EQ(cov.graph.pairs, (std::vector<PairCount>{{0, 1, 2}, {0, 2, 1}, {1, 2, 2}}));
}

TEST(ModelCovisibility, ModelWithoutPointsOrImagesIsRefused) {
  const colmap::Reconstruction no_points = MakeModel({1, 2}, {});
  try {
    ComputeModelCovisibility(no_points);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no 3D points"), std::string::npos);
  }
  EXPECT_THROW(ComputeModelCovisibility(colmap::Reconstruction{}), InputError);
}

TEST(ModelCovisibility, TrackNamingMissingImageIsRefused) {
  colmap::Reconstruction rec = MakeModel({1, 2}, {{1, 2}});
  rec.points3D.begin()->second.track.push_back({99, 0});
  EXPECT_THROW(ComputeModelCovisibility(rec), InputError);
}

TEST(ModelCovisibility, SyntheticModelMatchesTrackTable) {
  SyntheticTrackOptions opt;
  opt.num_images = 90;
  opt.num_points = 3000;
  opt.duplicate_fraction = 0.01;
  const TrackTable tracks = MakeSyntheticTracks(opt);
  const colmap::Reconstruction rec = MakeReconstructionFromTracks(tracks);
  EXPECT_NO_THROW(rec.Check());
  const ModelCovisibility from_model = ComputeModelCovisibility(rec);
  EXPECT_EQ(from_model.graph.pairs, testing::BruteForcePairs(tracks));
  EXPECT_EQ(from_model.graph.views[0].name, "img_000001.jpg");
}

// A model that went through the real COLMAP binary: our text writer, then
// `colmap model_converter` to binary, then our binary reader.
TEST(ModelCovisibility, ModelWrittenByColmap) {
  if (std::system("colmap help > /dev/null 2>&1") != 0) GTEST_SKIP() << "colmap not installed";
  carf::testing::TempDir dir;
  const colmap::Reconstruction rec = CraftedModel();
  colmap::WriteReconstruction(rec, dir / "txt", colmap::ModelFormat::kText);
  fs::create_directories(dir / "bin");
  const auto r = carf::testing::RunCommand("QT_QPA_PLATFORM=offscreen colmap model_converter --input_path " +
                                           carf::testing::Quote(dir / "txt") + " --output_path " +
                                           carf::testing::Quote(dir / "bin") + " --output_type BIN");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_TRUE(fs::is_regular_file(dir / "bin" / "points3D.bin"));
  const colmap::Reconstruction read = colmap::ReadReconstruction(dir / "bin");
  ExpectCraftedGraph(ComputeModelCovisibility(read).graph);
}

}  // namespace
}  // namespace carf::pairs
