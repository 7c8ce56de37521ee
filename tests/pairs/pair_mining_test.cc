#include "carf/pairs/pair_mining.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/pairs/mine_pairs_stage.h"
#include "carf/pairs/model_covisibility.h"
#include "carf/pairs/synthetic_tracks.h"

namespace carf::pairs {
namespace {

// Views A..F with |P| = 10, 10, 4, 20, 0, 5:
//   A-B shares 5 (min 0.5, jaccard 1/3), A-C 2 (min 0.5, jaccard 1/6),
//   B-D 3 (min 0.3, jaccard 1/9), C-D 1 (min 0.25, jaccard 1/23);
//   E observes nothing, F shares nothing.
constexpr view_t A = 0, B = 1, C = 2, D = 3, E = 4, F = 5;
CovisibilityGraph CraftedGraph() {
  CovisibilityGraph g;
  const uint32_t sizes[] = {10, 10, 4, 20, 0, 5};
  for (view_t v = 0; v < 6; ++v) g.views.push_back({v + 1, std::string(1, static_cast<char>('A' + v)), sizes[v]});
  g.pairs = {{A, B, 5}, {A, C, 2}, {B, D, 3}, {C, D, 1}};
  g.CheckInvariants();
  return g;
}

std::vector<std::pair<view_t, view_t>> Kept(const MinedPairs& m) {
  std::vector<std::pair<view_t, view_t>> out;
  for (const MinedPair& p : m.pairs) out.emplace_back(p.view_a, p.view_b);
  return out;
}

const UnpairedView* FindUnpaired(const MinedPairs& m, view_t v) {
  for (const UnpairedView& u : m.unpaired) {
    if (u.view == v) return &u;
  }
  return nullptr;
}

TEST(OverlapScores, Formulas) {
  EXPECT_DOUBLE_EQ(OverlapMin(5, 10, 20), 0.5);
  EXPECT_DOUBLE_EQ(Jaccard(5, 10, 20), 5.0 / 25.0);
  EXPECT_DOUBLE_EQ(OverlapMin(4, 4, 100), 1.0);  // subset
  EXPECT_DOUBLE_EQ(OverlapMin(0, 0, 10), 0.0);
  EXPECT_DOUBLE_EQ(Jaccard(0, 0, 0), 0.0);
  // Symmetric by construction.
  EXPECT_EQ(OverlapMin(3, 7, 9), OverlapMin(3, 9, 7));
  EXPECT_EQ(Jaccard(3, 7, 9), Jaccard(3, 9, 7));
}

TEST(MinePairs, ThresholdIsInclusiveAndScoresAreComputed) {
  PairMiningOptions opt;  // min, 0.3, no limit
  const MinedPairs m = MinePairs(CraftedGraph(), opt);
  EXPECT_EQ(Kept(m), (std::vector<std::pair<view_t, view_t>>{{A, B}, {A, C}, {B, D}}));
  EXPECT_EQ(m.num_covisible_pairs, 4u);
  EXPECT_EQ(m.num_candidate_pairs, 3u);
  EXPECT_DOUBLE_EQ(m.pairs[0].overlap_min, 0.5);
  EXPECT_DOUBLE_EQ(m.pairs[0].jaccard, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.pairs[2].score, 0.3);  // exactly at the threshold: kept
  EXPECT_EQ(m.num_partners, (std::vector<uint32_t>{2, 2, 1, 1, 0, 0}));
}

TEST(MinePairs, HigherThresholdReportsBelowThreshold) {
  PairMiningOptions opt;
  opt.min_overlap = 0.31;
  const MinedPairs m = MinePairs(CraftedGraph(), opt);
  EXPECT_EQ(Kept(m), (std::vector<std::pair<view_t, view_t>>{{A, B}, {A, C}}));
  const UnpairedView* d = FindUnpaired(m, D);
  ASSERT_NE(d, nullptr);
  EXPECT_EQ(d->reason, UnpairedReason::kBelowThreshold);
  EXPECT_DOUBLE_EQ(d->best_score, 0.3);
}

TEST(MinePairs, ThresholdOneKeepsOnlySubsets) {
  CovisibilityGraph g = CraftedGraph();
  g.pairs = {{A, C, 4}};  // C's 4 points all in A
  PairMiningOptions opt;
  opt.min_overlap = 1.0;
  EXPECT_EQ(Kept(MinePairs(g, opt)), (std::vector<std::pair<view_t, view_t>>{{A, C}}));
}

TEST(MinePairs, JaccardMetric) {
  PairMiningOptions opt;
  opt.metric = OverlapMetric::kJaccard;
  const MinedPairs m = MinePairs(CraftedGraph(), opt);
  EXPECT_EQ(Kept(m), (std::vector<std::pair<view_t, view_t>>{{A, B}}));
  EXPECT_DOUBLE_EQ(m.pairs[0].score, 1.0 / 3.0);
  EXPECT_EQ(FindUnpaired(m, C)->reason, UnpairedReason::kBelowThreshold);
}

TEST(MinePairs, ReportsEveryViewWithoutPartner) {
  const MinedPairs m = MinePairs(CraftedGraph(), PairMiningOptions{});
  ASSERT_EQ(m.unpaired.size(), 2u);
  EXPECT_EQ(m.unpaired[0].view, E);
  EXPECT_EQ(m.unpaired[0].reason, UnpairedReason::kNoObservations);
  EXPECT_EQ(m.unpaired[1].view, F);
  EXPECT_EQ(m.unpaired[1].reason, UnpairedReason::kNoCovisibleView);
  EXPECT_EQ(UnpairedReasonName(UnpairedReason::kPartnerLimit), "partner_limit");
}

TEST(MinePairs, MaxPartnersOneIsGreedyByScore) {
  PairMiningOptions opt;
  opt.max_partners = 1;
  const MinedPairs m = MinePairs(CraftedGraph(), opt);
  // A-B (0.5, 5 shared) beats A-C (0.5, 2 shared); then A and B are full.
  EXPECT_EQ(Kept(m), (std::vector<std::pair<view_t, view_t>>{{A, B}}));
  EXPECT_EQ(FindUnpaired(m, C)->reason, UnpairedReason::kPartnerLimit);
  EXPECT_EQ(FindUnpaired(m, D)->reason, UnpairedReason::kPartnerLimit);
}

TEST(MinePairs, MaxPartnersTwoKeepsAll) {
  PairMiningOptions opt;
  opt.max_partners = 2;
  EXPECT_EQ(MinePairs(CraftedGraph(), opt).pairs.size(), 3u);
}

TEST(MinePairs, MaxPartnersIsNeverExceededAndSelectionIsMaximal) {
  SyntheticTrackOptions synth;
  synth.num_images = 120;
  synth.num_points = 8000;
  ModelCovisibility cov = ComputeTrackCovisibility(MakeSyntheticTracks(synth), std::vector<ViewInfo>(120));
  for (view_t v = 0; v < 120; ++v) cov.graph.views[v].image_id = v;
  for (const int k : {1, 2, 3, 7}) {
    PairMiningOptions opt;
    opt.min_overlap = 0.05;
    opt.max_partners = k;
    const MinedPairs m = MinePairs(cov.graph, opt);
    std::vector<uint32_t> count(120, 0);
    for (const MinedPair& p : m.pairs) {
      EXPECT_GE(p.score, opt.min_overlap);
      ++count[p.view_a], ++count[p.view_b];
    }
    for (view_t v = 0; v < 120; ++v) EXPECT_LE(count[v], static_cast<uint32_t>(k));
    EXPECT_EQ(count, m.num_partners);
    // Greedy maximality: every candidate left out has a full endpoint.
    PairMiningOptions unlimited = opt;
    unlimited.max_partners = 0;
    const MinedPairs all = MinePairs(cov.graph, unlimited);
    size_t ki = 0;
    for (const MinedPair& p : all.pairs) {
      const bool kept = ki < m.pairs.size() && m.pairs[ki].view_a == p.view_a && m.pairs[ki].view_b == p.view_b;
      if (kept) {
        ++ki;
      } else {
        EXPECT_TRUE(count[p.view_a] == static_cast<uint32_t>(k) || count[p.view_b] == static_cast<uint32_t>(k));
      }
    }
    EXPECT_EQ(ki, m.pairs.size());
  }
}

TEST(PairMiningOptions, RejectsThresholdOutsideUnitInterval) {
  for (const double bad : {0.0, -0.1, 1.0000001, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    PairMiningOptions opt;
    opt.min_overlap = bad;
    EXPECT_THROW(opt.Check(), InputError) << bad;
  }
  PairMiningOptions ok;
  ok.min_overlap = 1.0;
  EXPECT_NO_THROW(ok.Check());
  ok.min_overlap = 1e-9;
  EXPECT_NO_THROW(ok.Check());
}

TEST(PairMiningOptions, RejectsNegativePartnersAndDepthMetric) {
  PairMiningOptions opt;
  opt.max_partners = -1;
  EXPECT_THROW(opt.Check(), InputError);
  opt.max_partners = 0;
  opt.metric = OverlapMetric::kDepth;
  try {
    opt.Check();
    FAIL() << "depth accepted";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), kDepthMetricUnavailable);
  }
}

TEST(OverlapMetric, ParseNames) {
  EXPECT_EQ(ParseOverlapMetric("min"), OverlapMetric::kMin);
  EXPECT_EQ(ParseOverlapMetric("jaccard"), OverlapMetric::kJaccard);
  EXPECT_EQ(ParseOverlapMetric("depth"), OverlapMetric::kDepth);
  EXPECT_THROW(ParseOverlapMetric("iou"), InputError);
  EXPECT_EQ(OverlapMetricName(OverlapMetric::kJaccard), "jaccard");
}

}  // namespace
}  // namespace carf::pairs
