#include "carf/gs_train/densify.h"

#include <cmath>

#include <gtest/gtest.h>

namespace carf::gs_train {
namespace {

constexpr double kExtent = 1.0;

// Five crafted Gaussians (percent_dense 0.01 x extent 1 separates small from large):
//   0 small, high gradient   -> clone
//   1 large, high gradient   -> split
//   2 small, low gradient    -> kept
//   3 transparent            -> pruned
//   4 huge (0.5 > 0.1 x extent), low gradient -> pruned only with prune_big
struct Crafted {
  splat::GaussianSet g;
  AdamState adam;
  DensifyStats stats;
};

Crafted MakeCrafted() {
  Crafted c;
  c.g.sh_degree = 0;
  c.g.Resize(5);
  const float scales[5] = {0.005f, 0.05f, 0.005f, 0.005f, 0.5f};
  const float grads[5] = {3e-4f, 5e-4f, 1e-4f, 0.0f, 0.0f};
  for (int i = 0; i < 5; ++i) {
    for (int a = 0; a < 3; ++a) {
      c.g.means[i * 3 + a] = static_cast<float>(i) + 0.1f * a;
      c.g.log_scales[i * 3 + a] = std::log(scales[i]);
      c.g.sh[i * 3 + a] = 0.1f * i;
    }
    c.g.logit_opacities[i] = i == 3 ? std::log(0.001f / 0.999f) : 0.0f;
  }
  InitAdamState(c.g, &c.adam);
  c.stats.Reset(5);
  for (int i = 0; i < 5; ++i) {
    c.stats.grad_accum[i] = 2 * grads[i];
    c.stats.denom[i] = 2;
    for (int k = 0; k < kNumParamGroups; ++k) {
      fitting::AdamMoments& m = c.adam.groups[k];
      const size_t w = m.m.size() / 5;
      for (size_t j = 0; j < w; ++j) {
        m.m[i * w + j] = 1.0f + i;
        m.v[i * w + j] = 10.0f + i;
      }
    }
  }
  return c;
}

TEST(DensifyTest, ClonesSplitsAndPrunesCraftedCases) {
  Crafted c = MakeCrafted();
  DensifyOptions o;
  fitting::Rng rng(1);
  const DensifyResult r = DensifyAndPrune(o, kExtent, /*prune_big=*/false, &rng, &c.g, &c.adam, &c.stats);
  EXPECT_EQ(r.cloned, 1u);
  EXPECT_EQ(r.split, 1u);
  EXPECT_EQ(r.pruned, 1u);  // the transparent one
  ASSERT_EQ(c.g.size(), 6u);  // 5 - 1 split parent + 1 clone + 2 children - 1 pruned
  c.g.Check();
  // Order: survivors 0, 2, 4, then the clone of 0, then the two children of 1.
  EXPECT_FLOAT_EQ(c.g.means[0 * 3], 0.0f);
  EXPECT_FLOAT_EQ(c.g.means[1 * 3], 2.0f);
  EXPECT_FLOAT_EQ(c.g.means[2 * 3], 4.0f);
  EXPECT_FLOAT_EQ(c.g.means[3 * 3], 0.0f);  // clone: same position and scale
  EXPECT_FLOAT_EQ(c.g.log_scales[3 * 3], std::log(0.005f));
  for (int child = 4; child < 6; ++child) {
    EXPECT_NEAR(c.g.log_scales[child * 3], std::log(0.05f / 1.6f), 1e-6);
    EXPECT_NEAR(c.g.means[child * 3], 1.0f, 6 * 0.05f);
    EXPECT_FLOAT_EQ(c.g.sh[child * 3], 0.1f);
  }
  // Adam moments move with their Gaussians; new ones start at zero.
  for (int k = 0; k < kNumParamGroups; ++k) {
    const fitting::AdamMoments& m = c.adam.groups[k];
    const size_t w = m.m.size() / 6;
    ASSERT_EQ(m.m.size(), 6 * w);
    EXPECT_FLOAT_EQ(m.m[0 * w], 1.0f);
    EXPECT_FLOAT_EQ(m.m[1 * w], 3.0f);
    EXPECT_FLOAT_EQ(m.v[2 * w], 14.0f);
    for (int j = 3; j < 6; ++j) {
      EXPECT_EQ(m.m[j * w], 0.0f);
      EXPECT_EQ(m.v[j * w], 0.0f);
    }
  }
  // Statistics are reset after densification.
  EXPECT_EQ(c.stats.denom.size(), 6u);
  for (int d : c.stats.denom) EXPECT_EQ(d, 0);
}

TEST(DensifyTest, PrunesOversizedWhenAsked) {
  Crafted c = MakeCrafted();
  fitting::Rng rng(1);
  const DensifyResult r = DensifyAndPrune(DensifyOptions{}, kExtent, /*prune_big=*/true, &rng, &c.g, &c.adam, &c.stats);
  EXPECT_EQ(r.pruned, 2u);
  EXPECT_EQ(c.g.size(), 5u);
}

TEST(DensifyTest, CapKeepsTheStrongestCandidates) {
  Crafted c = MakeCrafted();
  DensifyOptions o;
  o.max_gaussians = 6;  // room for one more: the split (higher gradient) wins
  fitting::Rng rng(1);
  const DensifyResult r = DensifyAndPrune(o, kExtent, false, &rng, &c.g, &c.adam, &c.stats);
  EXPECT_EQ(r.split, 1u);
  EXPECT_EQ(r.cloned, 0u);
  EXPECT_LE(r.before - r.split + 2 * r.split + r.cloned, 6u);
}

TEST(DensifyTest, StatsUseNdcUnitsAndVisibility) {
  DensifyStats s;
  s.Reset(2);
  const std::vector<float> g2d = {1e-4f, 0.0f, 5.0f, 5.0f};
  s.Accumulate(g2d, {3, 0}, 40, 20);
  EXPECT_NEAR(s.grad_accum[0], 1e-4 * 20, 1e-9);
  EXPECT_EQ(s.denom[0], 1);
  EXPECT_EQ(s.denom[1], 0);  // culled: not counted
  EXPECT_EQ(s.max_radii[0], 3.0f);
}

TEST(DensifyTest, OpacityResetClampsAndZeroesMoments) {
  Crafted c = MakeCrafted();
  const int64_t step = c.adam[ParamGroup::kLogitOpacities].step = 7;
  ResetOpacities(0.01, &c.g, &c.adam);
  for (size_t i = 0; i < c.g.size(); ++i) {
    const double op = 1 / (1 + std::exp(-c.g.logit_opacities[i]));
    EXPECT_LE(op, 0.01 + 1e-6);
  }
  EXPECT_NEAR(1 / (1 + std::exp(-c.g.logit_opacities[3])), 0.001, 1e-6);  // already lower: kept
  for (float m : c.adam[ParamGroup::kLogitOpacities].m) EXPECT_EQ(m, 0.0f);
  EXPECT_EQ(c.adam[ParamGroup::kLogitOpacities].step, step);
  EXPECT_EQ(c.adam[ParamGroup::kMeans].m[0], 1.0f);  // other groups untouched
}

TEST(DensifyTest, RaiseShDegreeWidensParametersAndMoments) {
  Crafted c = MakeCrafted();
  RaiseShDegree(&c.g, &c.adam);
  EXPECT_EQ(c.g.sh_degree, 1);
  ASSERT_EQ(c.g.sh.size(), 5u * 4 * 3);
  ASSERT_EQ(c.adam[ParamGroup::kSh].m.size(), 5u * 4 * 3);
  EXPECT_FLOAT_EQ(c.g.sh[2 * 12 + 1], 0.2f);  // DC of Gaussian 2 kept
  EXPECT_EQ(c.g.sh[2 * 12 + 3], 0.0f);        // new coefficient
  EXPECT_FLOAT_EQ(c.adam[ParamGroup::kSh].m[2 * 12], 3.0f);
  EXPECT_EQ(c.adam[ParamGroup::kSh].m[2 * 12 + 5], 0.0f);
  c.g.Check();
}

}  // namespace
}  // namespace carf::gs_train
