#include "carf/pairs/covisibility_index.h"

#include <random>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/pairs/synthetic_tracks.h"
#include "pairs/test_models.h"

namespace carf::pairs {
namespace {

using testing::BruteForcePairs;

// Views 0..3; P_0 = P_1 = {0, 1, 2, 4}, P_2 = {2, 3}, P_3 = {3, 5}.
TrackTable CraftedTracks() {
  TrackTable t;
  t.num_views = 4;
  t.AddTrack({1, 0});
  t.AddTrack({0, 1});
  t.AddTrack({2, 0, 1});
  t.AddTrack({3, 2});
  t.AddTrack({0, 1, 0});  // view 0 twice: counts once
  t.AddTrack({3});        // seen by one view only
  t.AddTrack({});         // seen by none
  return t;
}

TEST(CovisibilityIndex, CraftedCountsAndStats) {
  const CovisibilityIndex index = CovisibilityIndex::Build(CraftedTracks());
  EXPECT_EQ(index.num_views(), 4u);
  EXPECT_EQ(index.num_points(), 7u);
  EXPECT_EQ(index.NumPoints(0), 4u);
  EXPECT_EQ(index.NumPoints(1), 4u);
  EXPECT_EQ(index.NumPoints(2), 2u);
  EXPECT_EQ(index.NumPoints(3), 2u);
  const std::vector<PairCount> expected = {{0, 1, 4}, {0, 2, 1}, {1, 2, 1}, {2, 3, 1}};
  EXPECT_EQ(index.CountSharedPoints(), expected);

  EXPECT_EQ(index.stats().duplicate_observations, 1u);
  EXPECT_EQ(index.stats().empty_tracks, 1u);
  EXPECT_EQ(index.stats().single_view_tracks, 1u);
  EXPECT_EQ(index.stats().num_observations, 12u);  // after dedup

  // Both directions are sorted and deduped; points are renumbered by first
  // view (input 0, 1, 2, 4 see view 0 first, then 3, then 5, then empty 6).
  std::vector<point_t> input_order;
  for (point_t q = 0; q < 7; ++q) input_order.push_back(index.InputPoint(q));
  EXPECT_EQ(input_order, (std::vector<point_t>{0, 1, 2, 4, 3, 5, 6}));
  const auto points = index.PointsOf(0);
  EXPECT_EQ(std::vector<point_t>(points.begin(), points.end()), (std::vector<point_t>{0, 1, 2, 3}));
  const auto views = index.ViewsOf(3);  // input point 4 = {0, 1, 0}
  EXPECT_EQ(std::vector<view_t>(views.begin(), views.end()), (std::vector<view_t>{0, 1}));
  const auto views2 = index.ViewsOf(2);  // input point 2 = {2, 0, 1}
  EXPECT_EQ(std::vector<view_t>(views2.begin(), views2.end()), (std::vector<view_t>{0, 1, 2}));
}

TEST(CovisibilityIndex, SharedPointsIsSymmetricAndMatchesCounts) {
  const CovisibilityIndex index = CovisibilityIndex::Build(CraftedTracks());
  const std::vector<PairCount> counted = index.CountSharedPoints();
  for (view_t a = 0; a < 4; ++a) {
    for (view_t b = 0; b < 4; ++b) {
      EXPECT_EQ(index.SharedPoints(a, b), index.SharedPoints(b, a));
    }
  }
  for (const PairCount& p : counted) EXPECT_EQ(index.SharedPoints(p.view_a, p.view_b), p.shared);
  EXPECT_EQ(index.SharedPoints(0, 3), 0u);
  EXPECT_EQ(index.SharedPoints(2, 2), index.NumPoints(2));
}

TEST(CovisibilityIndex, MatchesBruteForceOnRandomTracks) {
  for (const uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    TrackTable t;
    t.num_views = 37;
    std::uniform_int_distribution<int> len(0, 9);
    std::uniform_int_distribution<view_t> view(0, t.num_views - 1);
    for (int p = 0; p < 700; ++p) {
      std::vector<view_t> track(len(rng));
      for (view_t& v : track) v = view(rng);  // duplicates on purpose
      t.AddTrack(track);
    }
    const std::vector<PairCount> expected = BruteForcePairs(t);
    const CovisibilityIndex index = CovisibilityIndex::Build(t);
    EXPECT_EQ(index.CountSharedPoints(), expected) << "seed " << seed;
  }
}

TEST(CovisibilityIndex, SyntheticTrajectoryMatchesBruteForceAndIsDeterministic) {
  SyntheticTrackOptions opt;
  opt.num_images = 150;  // > kViewsPerBlock, so several work blocks
  opt.num_points = 6000;
  opt.duplicate_fraction = 0.01;
  opt.revisit_fraction = 0.0;
  const TrackTable tracks = MakeSyntheticTracks(opt);
  const CovisibilityIndex index = CovisibilityIndex::Build(tracks);
  EXPECT_GT(index.stats().duplicate_observations, 0u);
  const std::vector<PairCount> first = index.CountSharedPoints();
  EXPECT_EQ(first, BruteForcePairs(tracks));
  EXPECT_EQ(index.CountSharedPoints(), first);
  // Locality: views far apart along the trajectory share nothing.
  for (const PairCount& p : first) {
    const uint32_t d = std::min(p.view_b - p.view_a, opt.num_images - (p.view_b - p.view_a));
    EXPECT_LT(d, 40u);
  }
}

TEST(CovisibilityIndex, RejectsViewOutOfRange) {
  TrackTable t;
  t.num_views = 2;
  t.AddTrack({0, 2});
  EXPECT_THROW(CovisibilityIndex::Build(t), InputError);
}

TEST(CovisibilityIndex, RejectsBrokenOffsets) {
  TrackTable t;
  t.num_views = 2;
  t.AddTrack({0, 1});
  t.track_offsets.back() = 5;
  EXPECT_THROW(CovisibilityIndex::Build(t), InputError);
}

TEST(CovisibilityIndex, EmptyTableHasNoPairs) {
  TrackTable t;
  t.num_views = 3;
  const CovisibilityIndex index = CovisibilityIndex::Build(t);
  EXPECT_TRUE(index.CountSharedPoints().empty());
  EXPECT_EQ(index.NumPoints(2), 0u);
}

}  // namespace
}  // namespace carf::pairs
