// Mask scores, the cross-view measures, language levels and the aggregation,
// each on crafted inputs whose answer is known by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "carf/core/error.h"
#include "carf/eval/cross_view.h"
#include "carf/eval/language_level.h"
#include "carf/eval/mask_metrics.h"
#include "carf/eval/scores.h"

namespace carf::eval {
namespace {

masks::MaskImage Rect(int w, int h, int x0, int y0, int x1, int y1, uint8_t value = 255) {
  masks::MaskImage m(w, h);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) m.at(x, y) = value;
  }
  return m;
}

TEST(MaskMetrics, CountsOverlappingRectangles) {
  // Prediction 4x4 at (0,0), truth 4x4 at (2,2): intersection 2x2 = 4, union 28.
  const MaskCounts c = CountMasks(Rect(8, 8, 0, 0, 4, 4), Rect(8, 8, 2, 2, 6, 6));
  EXPECT_EQ(c.intersection, 4u);
  EXPECT_EQ(c.predicted, 16u);
  EXPECT_EQ(c.truth, 16u);
  EXPECT_DOUBLE_EQ(c.IoU(), 4.0 / 28.0);
  EXPECT_DOUBLE_EQ(c.Precision(), 0.25);
  EXPECT_DOUBLE_EQ(c.Recall(), 0.25);
}

TEST(MaskMetrics, ThresholdIsAbove127AndEdgeCasesAreZero) {
  // 127 is outside, 128 inside (the ground truth's "> 127 is inside").
  const MaskCounts soft = CountMasks(Rect(4, 4, 0, 0, 2, 4, 128), Rect(4, 4, 0, 0, 4, 4, 127));
  EXPECT_EQ(soft.predicted, 8u);
  EXPECT_EQ(soft.truth, 0u);
  EXPECT_EQ(soft.IoU(), 0.0);
  const MaskCounts empty = CountMasks(masks::MaskImage(4, 4), Rect(4, 4, 0, 0, 1, 1));
  EXPECT_EQ(empty.Precision(), 0.0);
  EXPECT_EQ(empty.Recall(), 0.0);
  const MaskCounts same = CountMasks(Rect(4, 4, 1, 1, 3, 3), Rect(4, 4, 1, 1, 3, 3));
  EXPECT_EQ(same.IoU(), 1.0);
  EXPECT_THROW(CountMasks(masks::MaskImage(4, 4), masks::MaskImage(4, 5)), InputError);
}

TEST(CrossView, TopKTakesTheLargestWithTiesByIndex) {
  const std::vector<float> logits = {0.5f, 2.0f, 2.0f, -1.0f, 3.0f, 0.0f};
  const std::vector<uint32_t> all = {0, 1, 2, 3, 4, 5};
  EXPECT_EQ(TopK(logits, all, 0.5), (std::vector<uint32_t>{1, 2, 4}));
  EXPECT_EQ(TopK(logits, all, 0.3), (std::vector<uint32_t>{1, 4}));  // ceil(1.8) = 2: 4, then 1 before 2
  EXPECT_EQ(TopK(logits, {0, 3, 5}, 0.01), (std::vector<uint32_t>{0}));  // at least one
  EXPECT_TRUE(TopK(logits, {}, 0.5).empty());
  EXPECT_THROW(TopK(logits, all, 0.0), InputError);
  EXPECT_THROW(TopK(logits, all, 1.5), InputError);
}

TEST(CrossView, GvIouAndPearsonOnCraftedLogits) {
  // 10 Gaussians; 8 and 9 are not visible in b. Top 40% of the 8 visible = 4 (ceil 3.2).
  const std::vector<float> wa = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1}, wb = {2, 2, 2, 2, 2, 2, 2, 0.5, 0.01f, 0};
  const std::vector<uint32_t> v = JointlyVisible(wa, wb);  // 0.01 is below the visibility weight
  ASSERT_EQ(v.size(), 8u);
  const std::vector<float> a = {8, 7, 6, 5, 4, 3, 2, 1, 100, 100};
  const std::vector<float> b = {8, 7, 1, 2, 6, 5, 4, 3, -100, -100};
  // S_a = {0,1,2,3}, S_b = {0,1,4,5}: 2 shared of 6.
  const CrossViewScore s = ScoreCrossView(a, b, v, 0.4);
  EXPECT_DOUBLE_EQ(s.gv_iou, 2.0 / 6.0);
  EXPECT_EQ(s.visible, 8u);
  // Pearson by hand over the 8 visible values.
  double ma = 0, mb = 0;
  for (uint32_t i : v) {
    ma += a[i] / 8.0;
    mb += b[i] / 8.0;
  }
  double sab = 0, saa = 0, sbb = 0;
  for (uint32_t i : v) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  EXPECT_NEAR(s.pearson, sab / std::sqrt(saa * sbb), 1e-12);
  // Identical logits (a field without CAM): both measures are 1.
  const CrossViewScore same = ScoreCrossView(a, a, v, 0.4);
  EXPECT_DOUBLE_EQ(same.gv_iou, 1.0);
  EXPECT_NEAR(same.pearson, 1.0, 1e-12);
  // An affine map keeps rho at 1, a negation flips it.
  std::vector<float> neg(a.size());
  for (size_t i = 0; i < a.size(); ++i) neg[i] = -2 * a[i] + 1;
  EXPECT_NEAR(PearsonCorrelation(a, neg, v), -1.0, 1e-12);
  EXPECT_EQ(PearsonCorrelation(a, std::vector<float>(10, 3.0f), v), 0.0);  // constant side
  EXPECT_EQ(ScoreCrossView(a, b, {}, 0.4).gv_iou, 0.0);
}

TEST(LanguageLevel, TextRule) {
  EXPECT_EQ(LevelFromText("the bowl"), LanguageLevel::kNoun);
  EXPECT_EQ(LevelFromText("Chopsticks"), LanguageLevel::kNoun);
  EXPECT_EQ(LevelFromText("the white ceramic bowl"), LanguageLevel::kAttribute);
  EXPECT_EQ(LevelFromText("the white bowl left of the chopsticks"), LanguageLevel::kSpatial);
  EXPECT_EQ(LevelFromText("a cup next to the plate"), LanguageLevel::kSpatial);
  EXPECT_EQ(LevelFromText("the leftmost box"), LanguageLevel::kSpatial);
  EXPECT_STREQ(LanguageLevelName(LanguageLevel::kAttribute), "attribute");
}

TEST(Scores, AggregatesOverQueriesObjectsAndLevels) {
  auto row = [](const std::string& q, uint64_t inter, uint64_t pred, uint64_t truth) {
    ViewScore r;
    r.query = q;
    r.counts.intersection = inter;
    r.counts.predicted = pred;
    r.counts.truth = truth;
    return r;
  };
  // q0: IoUs 1 and 0.5; q1: 0.25; q2 (same object as q1): 0.75; q3 has no rows.
  const std::vector<ViewScore> rows = {row("q0", 4, 4, 4), row("q0", 2, 2, 4), row("q1", 1, 4, 1), row("q2", 3, 4, 3)};
  const auto per_query = AggregateByQuery(rows);
  ASSERT_EQ(per_query.size(), 3u);
  EXPECT_DOUBLE_EQ(per_query.at("q0").miou, 0.75);
  EXPECT_EQ(per_query.at("q0").views, 2u);
  EXPECT_DOUBLE_EQ(per_query.at("q0").precision, 1.0);
  EXPECT_DOUBLE_EQ(per_query.at("q0").recall, 0.75);
  EXPECT_DOUBLE_EQ(MeanOverQueries(per_query), (0.75 + 0.25 + 0.75) / 3);
  const std::vector<QueryInfo> queries = {{"q0", "a", "cup", LanguageLevel::kNoun},
                                          {"q1", "b", "bowl", LanguageLevel::kSpatial},
                                          {"q2", "c", "bowl", LanguageLevel::kSpatial},
                                          {"q3", "d", "plate", LanguageLevel::kAttribute}};
  // Objects: cup 0.75, bowl mean(0.25, 0.75) = 0.5.
  EXPECT_DOUBLE_EQ(MeanOverObjects(per_query, queries), (0.75 + 0.5) / 2);
  const auto levels = MeanByLevel(per_query, queries);
  EXPECT_DOUBLE_EQ(levels.at(LanguageLevel::kNoun), 0.75);
  EXPECT_DOUBLE_EQ(levels.at(LanguageLevel::kSpatial), 0.5);
  EXPECT_FALSE(levels.count(LanguageLevel::kAttribute));
  EXPECT_EQ(MeanOverQueries({}), 0.0);
}

}  // namespace
}  // namespace carf::eval
