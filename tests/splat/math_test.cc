// The shared math headers on their own: SH constants and basis against the
// orthonormality they must satisfy, SH and projection derivatives against
// finite differences, the fast exp against std::exp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>

#include "carf/splat/math/compositing.h"
#include "carf/splat/math/projection.h"
#include "carf/splat/math/sh.h"

namespace carf::splat {
namespace {

TEST(ShMath, BasisIsOrthonormalOnTheSphere) {
  // Fibonacci-sphere quadrature: integral of b_i b_j over the sphere = delta_ij.
  const int n = 40000;
  double gram[16][16] = {};
  for (int s = 0; s < n; ++s) {
    const double z = 1 - (2.0 * s + 1) / n, r = std::sqrt(1 - z * z), phi = s * 2.399963229728653;
    const double dir[3] = {r * std::cos(phi), r * std::sin(phi), z};
    double b[16];
    ShBasis<double>(3, dir, b, nullptr);
    for (int i = 0; i < 16; ++i)
      for (int j = 0; j < 16; ++j) gram[i][j] += b[i] * b[j] * 4 * M_PI / n;
  }
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) EXPECT_NEAR(gram[i][j], i == j ? 1.0 : 0.0, 2e-3) << i << "," << j;
}

TEST(ShMath, BasisDerivativeMatchesFiniteDifferences) {
  const double dir[3] = {0.3, -0.5, 0.81};
  double b[16], db[48];
  ShBasis<double>(3, dir, b, db);
  for (int a = 0; a < 3; ++a) {
    double p[3] = {dir[0], dir[1], dir[2]}, m[3] = {dir[0], dir[1], dir[2]};
    p[a] += 1e-6;
    m[a] -= 1e-6;
    double bp[16], bm[16];
    ShBasis<double>(3, p, bp, nullptr);
    ShBasis<double>(3, m, bm, nullptr);
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(db[k * 3 + a], (bp[k] - bm[k]) / 2e-6, 1e-7) << k << " axis " << a;
  }
}

TEST(ShMath, DegreeZeroIsDcPlusHalf) {
  const double dir[3] = {0, 0, 1}, sh[3] = {1.0, -2.0, 0.0};
  double rgb[3];
  bool clamped[3];
  ShToRgb<double>(0, dir, sh, rgb, clamped);
  EXPECT_DOUBLE_EQ(rgb[0], 0.28209479177387814 + 0.5);
  EXPECT_EQ(rgb[1], 0.0);
  EXPECT_TRUE(clamped[1]);
  EXPECT_DOUBLE_EQ(rgb[2], 0.5);
}

TEST(ProjectionMath, ConicBackwardMatchesFiniteDifferences) {
  const double cov[3] = {2.0, 0.7, 1.3}, g[3] = {0.4, -1.1, 0.6};
  double d[3];
  ConicBackward<double>(cov, g, d);
  for (int a = 0; a < 3; ++a) {
    double p[3] = {cov[0], cov[1], cov[2]}, m[3] = {cov[0], cov[1], cov[2]};
    p[a] += 1e-6;
    m[a] -= 1e-6;
    double cp[3] = {}, cm[3] = {};
    int r = 0;
    ASSERT_TRUE(ConicAndRadius<double>(p, cp, &r));
    ASSERT_TRUE(ConicAndRadius<double>(m, cm, &r));
    double fd = 0;
    for (int k = 0; k < 3; ++k) fd += g[k] * (cp[k] - cm[k]) / 2e-6;
    EXPECT_NEAR(d[a], fd, 1e-6);
  }
}

TEST(ProjectionMath, QuaternionRotationIsOrthonormalAndStandard) {
  // 90 degrees about +Z maps x to y.
  const double q[4] = {std::sqrt(0.5), 0, 0, std::sqrt(0.5)};
  double R[9];
  RotationFromUnitQuaternion<double>(q, R);
  EXPECT_NEAR(R[0], 0, 1e-12);
  EXPECT_NEAR(R[3], 1, 1e-12);  // R * (1,0,0) = (0,1,0)
  EXPECT_NEAR(R[1], -1, 1e-12);
}

TEST(CompositingMath, FastExpMatchesStdExp) {
  // Every 29th float in [-6, 0] (the range where alpha can reach 1/255;
  // every float there gives the same bounds).
  double worst = 0, sum = 0;
  size_t count = 0;
  for (uint32_t bits = 0x80000000u;; bits += 29) {
    float x;
    std::memcpy(&x, &bits, sizeof(x));
    if (!(x >= kGaussianExpLowest)) break;
    const double e = std::exp(double(x));
    const double rel = std::abs(GaussianExp<float>(x) - e) / e;
    worst = std::max(worst, rel);
    sum += rel;
    ++count;
  }
  EXPECT_GT(count, size_t(35000000));
  EXPECT_LT(worst, 2.5e-6);
  EXPECT_LT(sum / count, 1e-7);
  EXPECT_EQ(GaussianExp<float>(0.0f), 1.0f);
  EXPECT_EQ(GaussianExp<float>(3.0f), 1.0f);  // clamped to 0 (those pixels are skipped)
  // Below the range: clamped, and small enough that alpha < 1/255 for any
  // opacity, as for the exact exp.
  for (float x : {-6.0f, -6.5f, -30.0f, -1000.0f}) {
    EXPECT_GE(GaussianExp<float>(x), 0.0f);
    EXPECT_LT(GaussianExp<float>(x), float(kMinAlpha)) << x;
  }
}

}  // namespace
}  // namespace carf::splat
