#include "carf/synthscene/polynomial.h"

#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

namespace carf::synth {
namespace {

// Coefficients (constant first) of prod (t - r_i).
std::vector<double> FromRoots(const std::vector<double>& roots) {
  std::vector<double> c = {1.0};
  for (double r : roots) {
    std::vector<double> next(c.size() + 1, 0.0);
    for (size_t k = 0; k < c.size(); ++k) {
      next[k + 1] += c[k];
      next[k] -= r * c[k];
    }
    c = next;
  }
  return c;
}

TEST(Polynomial, QuadraticWithoutCancellation) {
  // Roots 1e-8 and 1e8: the naive formula loses the small root entirely.
  const auto r = SolveQuadratic(1.0, -(1e8 + 1e-8), 1.0);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_NEAR(r[0], 1e-8, 1e-20);
  EXPECT_NEAR(r[1], 1e8, 1e-4);
  EXPECT_TRUE(SolveQuadratic(1.0, 0.0, 1.0).empty());
  ASSERT_EQ(SolveQuadratic(0.0, 2.0, -4.0).size(), 1u);
  EXPECT_DOUBLE_EQ(SolveQuadratic(0.0, 2.0, -4.0)[0], 2.0);
}

TEST(Polynomial, QuarticDistinctRoots) {
  const std::vector<double> roots = {-1.5, 0.25, 2.0, 3.75};
  const auto found = RealRootsInInterval(FromRoots(roots), -10.0, 10.0);
  ASSERT_EQ(found.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_NEAR(found[i], roots[i], 1e-12);
}

TEST(Polynomial, QuarticClusteredRootsAndInterval) {
  // Two roots 1e-5 apart, as a grazing ray through a torus gives.
  const std::vector<double> roots = {0.5, 0.50001, 1.2, 1.3};
  auto found = RealRootsInInterval(FromRoots(roots), 0.0, 2.0);
  ASSERT_EQ(found.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_NEAR(found[i], roots[i], 1e-9);
  // Only roots inside the interval are reported.
  found = RealRootsInInterval(FromRoots(roots), 0.6, 1.25);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_NEAR(found[0], 1.2, 1e-12);
}

TEST(Polynomial, QuarticWithoutRealRoots) {
  // (t^2 + 1)(t^2 + 4)
  EXPECT_TRUE(RealRootsInInterval({4.0, 0.0, 5.0, 0.0, 1.0}, -100.0, 100.0).empty());
}

TEST(Polynomial, RandomQuarticsMatchTheirRoots) {
  uint64_t state = 12345;
  auto next = [&]() {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  };
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<double> roots(4);
    for (double& r : roots) r = -3.0 + 6.0 * next();
    std::sort(roots.begin(), roots.end());
    bool separated = true;
    for (int i = 0; i < 3; ++i) separated &= roots[i + 1] - roots[i] > 1e-3;
    if (!separated) continue;
    const auto found = RealRootsInInterval(FromRoots(roots), -4.0, 4.0);
    ASSERT_EQ(found.size(), 4u) << "trial " << trial;
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(found[i], roots[i], 1e-8);
  }
}

}  // namespace
}  // namespace carf::synth
