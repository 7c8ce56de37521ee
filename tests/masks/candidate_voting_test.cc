#include "carf/masks/candidate_voting.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"

namespace carf::masks {
namespace {

// A w x h mask with the rectangle [x0, x1) x [y0, y1) set.
MaskImage Rect(int x0, int y0, int x1, int y1, int w = 20, int h = 20) {
  MaskImage m(w, h);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) m.at(x, y) = 255;
  return m;
}

TEST(CandidateVoting, ConfidenceWeightedIoUScores) {
  // a and b overlap (IoU 16/20 = 0.8 ... computed below), c is elsewhere.
  const MaskImage a = Rect(0, 0, 4, 4);   // 16 px
  const MaskImage b = Rect(0, 0, 4, 5);   // 20 px, IoU(a, b) = 16 / 20
  const MaskImage c = Rect(10, 10, 14, 14);
  const VotingResult r = VoteCandidates({&a, &b, &c}, {0.5, 0.9, 1.0}, VotingOptions{});
  EXPECT_NEAR(r.scores[0], 0.8 * 0.5 * 0.9, 1e-12);
  EXPECT_NEAR(r.scores[1], 0.8 * 0.5 * 0.9, 1e-12);
  EXPECT_EQ(r.scores[2], 0.0);
  // a and b tie; b has the higher confidence.
  EXPECT_EQ(r.chosen, 1);
  EXPECT_NEAR(r.score, 0.36, 1e-12);
  // The most confident candidate does not win alone: agreement does.
  EXPECT_NE(r.chosen, 2);
}

TEST(CandidateVoting, ConsensusBeatsConfidence) {
  const MaskImage t1 = Rect(0, 0, 5, 5), t2 = Rect(0, 0, 5, 6), t3 = Rect(1, 0, 5, 5);
  const MaskImage wrong = Rect(12, 12, 18, 18);
  const VotingResult r = VoteCandidates({&wrong, &t1, &t2, &t3}, {0.99, 0.6, 0.7, 0.5}, VotingOptions{});

  const double s1 = 25.0 / 30 * 0.6 * 0.7 + 20.0 / 25 * 0.6 * 0.5;
  const double s2 = 25.0 / 30 * 0.6 * 0.7 + 20.0 / 30 * 0.7 * 0.5;
  EXPECT_NEAR(r.scores[1], s1, 1e-12);
  EXPECT_NEAR(r.scores[2], s2, 1e-12);
  EXPECT_EQ(r.chosen, s2 > s1 ? 2 : 1);
}

TEST(CandidateVoting, DropsCandidatesAboveTheAreaCapAndEmptyOnes) {
  const MaskImage big = Rect(0, 0, 20, 20);       // 100 %
  const MaskImage big2 = Rect(0, 0, 20, 19);      // 95 %, agrees with big
  const MaskImage small = Rect(2, 2, 6, 6);       // 4 %
  const MaskImage empty(20, 20);
  const VotingResult r = VoteCandidates({&big, &big2, &small, &empty}, {0.9, 0.9, 0.3, 1.0}, VotingOptions{});
  EXPECT_TRUE(r.dropped[0]);
  EXPECT_TRUE(r.dropped[1]);
  EXPECT_FALSE(r.dropped[2]);
  EXPECT_TRUE(r.dropped[3]);
  EXPECT_EQ(r.chosen, 2);  // the only one kept, score 0
  EXPECT_EQ(r.score, 0.0);
  // A higher cap lets the agreeing large pair win.
  VotingOptions loose;
  loose.max_area_fraction = 1.0;
  EXPECT_NE(VoteCandidates({&big, &big2, &small}, {0.9, 0.9, 0.3}, loose).chosen, 2);
  // All dropped: no mask.
  EXPECT_EQ(VoteCandidates({&big, &big2}, {0.9, 0.9}, VotingOptions{}).chosen, -1);
}

TEST(CandidateVoting, SingleCandidateIsKeptAsIs) {
  const MaskImage big = Rect(0, 0, 20, 20);
  const VotingResult r = VoteCandidates({&big}, {0.7}, VotingOptions{});
  EXPECT_EQ(r.chosen, 0);
  EXPECT_EQ(r.score, 0.7);
  EXPECT_FALSE(r.dropped[0]);
}

TEST(CandidateVoting, OptionsAreChecked) {
  VotingOptions o;
  o.max_area_fraction = 0.0;
  EXPECT_THROW(o.Check(), InputError);
  o.max_area_fraction = 1.5;
  EXPECT_THROW(o.Check(), InputError);
  o.max_area_fraction = 1.0;
  EXPECT_NO_THROW(o.Check());
}

}  // namespace
}  // namespace carf::masks
