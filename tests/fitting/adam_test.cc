#include "carf/fitting/adam.h"

#include <cmath>

#include <gtest/gtest.h>

namespace carf::fitting {
namespace {

TEST(AdamTest, FirstStepMatchesHandComputation) {
  // Step 1: m = 0.1 g, v = 0.001 g^2, m_hat = g, v_hat = g^2, so the update
  // is lr * g / (|g| + eps) = lr * sign(g).
  AdamOptions o;
  AdamMoments mo;
  mo.m.assign(3, 0.0f);
  mo.v.assign(3, 0.0f);
  std::vector<float> p = {1.0f, -2.0f, 0.5f};
  const std::vector<float> g = {0.5f, -4.0f, 0.0f};
  AdamUpdate(o, 0.01, g.data(), 3, p.data(), &mo);
  EXPECT_EQ(mo.step, 1);
  EXPECT_NEAR(p[0], 1.0f - 0.01f, 1e-7);
  EXPECT_NEAR(p[1], -2.0f + 0.01f, 1e-7);
  EXPECT_FLOAT_EQ(p[2], 0.5f);
  EXPECT_FLOAT_EQ(mo.m[0], 0.05f);
  EXPECT_FLOAT_EQ(mo.v[1], 0.016f);
}

TEST(AdamTest, SecondStepMatchesHandComputation) {
  AdamOptions o;
  AdamMoments mo;
  mo.m.assign(1, 0.0f);
  mo.v.assign(1, 0.0f);
  std::vector<float> p = {0.0f};
  const float g1 = 1.0f, g2 = -3.0f;
  AdamUpdate(o, 0.1, &g1, 1, p.data(), &mo);
  AdamUpdate(o, 0.1, &g2, 1, p.data(), &mo);
  // By hand: m2 = 0.9*0.1 + 0.1*(-3) = -0.21; v2 = 0.999*0.001 + 0.001*9 = 0.009999
  const double m2 = -0.21, v2 = 0.009999;
  const double mhat = m2 / (1 - 0.81), vhat = v2 / (1 - 0.999 * 0.999);
  const double expected = -0.1 - 0.1 * mhat / (std::sqrt(vhat) + 1e-15);
  EXPECT_NEAR(p[0], expected, 1e-6);
  EXPECT_NEAR(mo.m[0], m2, 1e-7);
  EXPECT_NEAR(mo.v[0], v2, 1e-8);
  EXPECT_EQ(mo.step, 2);
}

TEST(AdamTest, PerValueRatesRepeatWithPeriod) {
  AdamOptions o;
  AdamMoments mo;
  mo.m.assign(4, 0.0f);
  mo.v.assign(4, 0.0f);
  std::vector<float> p(4, 0.0f);
  const std::vector<float> g(4, 1.0f);
  const double lrs[2] = {0.1, 0.001};
  AdamUpdate(o, 0.0, g.data(), 4, p.data(), &mo, lrs, 2);
  EXPECT_NEAR(p[0], -0.1, 1e-7);
  EXPECT_NEAR(p[1], -0.001, 1e-9);
  EXPECT_NEAR(p[2], -0.1, 1e-7);
  EXPECT_NEAR(p[3], -0.001, 1e-9);
}

}  // namespace
}  // namespace carf::fitting
