#include "carf/gs_train/image_loss.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "carf/fitting/training_views.h"

#include "carf/core/error.h"
#include "carf/gs_train/pretrain_options.h"

namespace carf::gs_train {
namespace {

std::vector<double> RandomImage(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = u(rng);
  return v;
}

TEST(SsimTest, IdenticalImagesGiveOne) {
  const PlanarImageShape shape{3, 9, 13};
  const std::vector<double> a = RandomImage(shape.size(), 1);
  EXPECT_NEAR(Ssim<double>(shape, a.data(), a.data()), 1.0, 1e-12);
}

// Central differences of SSIM with respect to a at the given pixels against
// grad: the worst absolute difference and the largest difference quotient.
struct FdResult {
  double max_err = 0, max_grad = 0;
};
FdResult CheckSsimGradient(const PlanarImageShape& shape, std::vector<double> a, const std::vector<double>& b,
                           const std::vector<double>& grad, const std::vector<size_t>& pixels) {
  const double h = 1e-6;
  FdResult r;
  for (size_t i : pixels) {
    const double saved = a[i];
    a[i] = saved + h;
    const double plus = Ssim<double>(shape, a.data(), b.data());
    a[i] = saved - h;
    const double minus = Ssim<double>(shape, a.data(), b.data());
    a[i] = saved;
    const double fd = (plus - minus) / (2 * h);
    r.max_err = std::max(r.max_err, std::abs(fd - grad[i]));
    r.max_grad = std::max(r.max_grad, std::abs(fd));
  }
  return r;
}

TEST(SsimTest, GradientMatchesFiniteDifferences) {
  // Smaller than the window so that every pixel sees the zero-padded border.
  const PlanarImageShape shape{2, 7, 15};
  const std::vector<double> a = RandomImage(shape.size(), 2), b = RandomImage(shape.size(), 3);
  std::vector<double> grad;
  Ssim<double>(shape, a.data(), b.data(), &grad);
  ASSERT_EQ(grad.size(), shape.size());
  std::vector<size_t> all(shape.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  const FdResult r = CheckSsimGradient(shape, a, b, grad, all);
  EXPECT_GT(r.max_grad, 1e-4);
  EXPECT_LT(r.max_err, 1e-7 + 1e-5 * r.max_grad);
}

// The definition written out per pixel: 11 x 11 Gaussian window (sigma 1.5,
// normalised), zero padding outside the image, mean over pixels and channels.
double NaiveSsim(const PlanarImageShape& shape, const std::vector<double>& a, const std::vector<double>& b) {
  double win[11], sum = 0;
  for (int i = 0; i < 11; ++i) sum += win[i] = std::exp(-(i - 5) * (i - 5) / (2 * 1.5 * 1.5));
  for (double& v : win) v /= sum;
  const int H = shape.height, W = shape.width;
  double total = 0;
  for (int c = 0; c < shape.channels; ++c) {
    for (int y = 0; y < H; ++y) {
      for (int x = 0; x < W; ++x) {
        double ma = 0, mb = 0, eaa = 0, ebb = 0, eab = 0;
        for (int dy = -5; dy <= 5; ++dy) {
          for (int dx = -5; dx <= 5; ++dx) {
            const int yy = y + dy, xx = x + dx;
            if (yy < 0 || yy >= H || xx < 0 || xx >= W) continue;
            const double wt = win[dy + 5] * win[dx + 5];
            const double va = a[(static_cast<size_t>(c) * H + yy) * W + xx], vb = b[(static_cast<size_t>(c) * H + yy) * W + xx];
            ma += wt * va;
            mb += wt * vb;
            eaa += wt * va * va;
            ebb += wt * vb * vb;
            eab += wt * va * vb;
          }
        }
        const double c1 = 1e-4, c2 = 9e-4;
        total += ((2 * ma * mb + c1) * (2 * (eab - ma * mb) + c2)) /
                 ((ma * ma + mb * mb + c1) * (eaa - ma * ma + ebb - mb * mb + c2));
      }
    }
  }
  return total / static_cast<double>(shape.size());
}

TEST(SsimTest, MatchesThePerPixelDefinition) {
  // b is a (distorted) copy of a, so the value is far from 0 and 1; wide
  // enough for interior pixels, narrow enough that borders matter.
  const PlanarImageShape shape{3, 23, 31};
  const std::vector<double> a = RandomImage(shape.size(), 8), noise = RandomImage(shape.size(), 9);
  std::vector<double> b(shape.size());
  for (size_t i = 0; i < b.size(); ++i) b[i] = 0.7 * a[i] + 0.3 * noise[i] * (i % 3 == 0 ? 1.0 : 0.2);
  const double expected = NaiveSsim(shape, a, b);
  EXPECT_GT(expected, 0.2);
  EXPECT_LT(expected, 0.95);
  EXPECT_NEAR(Ssim<double>(shape, a.data(), b.data()), expected, 1e-12);
  // Swapping the images changes nothing (the definition is symmetric).
  EXPECT_NEAR(Ssim<double>(shape, b.data(), a.data()), expected, 1e-12);
}

// Images taller than one row band of the fused passes (64 rows): the bands'
// halos must give exactly the whole-image blur, value and gradient.
TEST(SsimTest, RowBandsMatchTheDefinitionAndFiniteDifferences) {
  // Three channels (tasks are (channel, band) pairs), wide enough for the
  // horizontal pass's in-place interior (w >= 20).
  const PlanarImageShape shape{3, 150, 31};
  const std::vector<double> a = RandomImage(shape.size(), 10);
  const std::vector<double> noise = RandomImage(shape.size(), 11);
  std::vector<double> b(shape.size());
  for (size_t i = 0; i < b.size(); ++i) b[i] = 0.6 * a[i] + 0.4 * noise[i];
  std::vector<double> grad;
  EXPECT_NEAR(Ssim<double>(shape, a.data(), b.data(), &grad), NaiveSsim(shape, a, b), 1e-12);
  // Pixels on both sides of the band borders (rows 50 and 100 of 150 in
  // three bands) and within a window of them.
  std::vector<size_t> pixels;
  const size_t plane = static_cast<size_t>(shape.height) * shape.width;
  for (int c : {0, 2})
    for (int y : {0, 44, 49, 50, 55, 95, 99, 100, 104, 149})
      for (int x : {0, 4, 15, 30}) pixels.push_back(c * plane + static_cast<size_t>(y) * shape.width + x);
  const FdResult r = CheckSsimGradient(shape, a, b, grad, pixels);
  EXPECT_GT(r.max_grad, 1e-6);
  EXPECT_LT(r.max_err, 1e-9 + 1e-5 * r.max_grad);
}

TEST(SsimTest, FloatAgreesWithDouble) {
  const PlanarImageShape shape{3, 20, 17};
  const std::vector<double> a = RandomImage(shape.size(), 4), b = RandomImage(shape.size(), 5);
  std::vector<float> af(a.begin(), a.end()), bf(b.begin(), b.end());
  EXPECT_NEAR(Ssim<float>(shape, af.data(), bf.data()), Ssim<double>(shape, a.data(), b.data()), 1e-5);
}

TEST(L1Test, ValueAndGradient) {
  const PlanarImageShape shape{1, 1, 4};
  const std::vector<double> a = {0.0, 0.5, 1.0, 0.25}, b = {0.5, 0.5, 0.0, 0.5};
  std::vector<double> grad;
  EXPECT_DOUBLE_EQ(L1<double>(shape, a.data(), b.data(), &grad), (0.5 + 0 + 1 + 0.25) / 4);
  EXPECT_DOUBLE_EQ(grad[0], -0.25);
  EXPECT_DOUBLE_EQ(grad[1], 0.0);
  EXPECT_DOUBLE_EQ(grad[2], 0.25);
}

TEST(PhotometricLossTest, CombinesL1AndDssim) {
  const PlanarImageShape shape{3, 12, 12};
  const std::vector<double> a = RandomImage(shape.size(), 6), b = RandomImage(shape.size(), 7);
  std::vector<float> af(a.begin(), a.end()), bf(b.begin(), b.end());
  std::vector<float> grad;
  const PhotometricLoss loss = PhotometricLossAndGradient(shape, af.data(), bf.data(), 0.2, &grad);
  EXPECT_NEAR(loss.loss, 0.8 * loss.l1 + 0.2 * (1 - loss.ssim), 1e-9);
  std::vector<float> g_l1, g_ssim;
  L1<float>(shape, af.data(), bf.data(), &g_l1);
  Ssim<float>(shape, af.data(), bf.data(), &g_ssim);
  EXPECT_NEAR(loss.l1, L1<float>(shape, af.data(), bf.data()), 1e-7);  // L1<float> rounds to float
  EXPECT_NEAR(loss.psnr, Psnr(shape, af.data(), bf.data()), 1e-9);
  ASSERT_EQ(grad.size(), shape.size());
  for (size_t i = 0; i < grad.size(); ++i) EXPECT_EQ(grad[i], 0.8f * g_l1[i] - 0.2f * g_ssim[i]) << i;
}

TEST(PsnrTest, KnownValue) {
  const PlanarImageShape shape{1, 1, 2};
  const float a[2] = {0.0f, 0.0f}, b[2] = {0.1f, 0.1f};
  EXPECT_NEAR(Psnr(shape, a, b), 20.0, 1e-5);
  EXPECT_TRUE(std::isinf(Psnr(shape, a, a)));
}

TEST(LearningRatesTest, PositionDecaysExponentially) {
  LearningRates lr;
  EXPECT_NEAR(lr.Position(0, 2.0), 3.2e-4, 1e-12);
  EXPECT_NEAR(lr.Position(30000, 2.0), 3.2e-6, 1e-14);
  EXPECT_NEAR(lr.Position(15000, 1.0), std::sqrt(1.6e-4 * 1.6e-6), 1e-12);
  EXPECT_NEAR(lr.Position(90000, 1.0), 1.6e-6, 1e-14);
}

TEST(PretrainOptionsTest, CheckRejectsBadValues) {
  PretrainOptions o;
  EXPECT_NO_THROW(o.Check());
  EXPECT_NO_THROW(PretrainOptions::Quick().Check());
  // The quick preset: no opacity reset within its 2000 steps, the
  // position rate on the reference's 30k-step decay.
  const PretrainOptions quick = PretrainOptions::Quick();
  EXPECT_GT(2 * quick.train.opacity_reset_interval, quick.train.steps);
  EXPECT_EQ(quick.train.lr.position_decay_steps, 30000);
  o.train.lr.position_decay_steps = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.train.steps = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.train.ssim_lambda = 1.5;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.views.downscale = 0.5;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.train.max_sh_degree = 4;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.train.num_downscales = -1;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.train.resolution_schedule = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = PretrainOptions();
  o.eval_steps = {0};
  EXPECT_THROW(o.Check(), InputError);
}

TEST(PretrainOptionsTest, CoarseToFineSchedule) {
  PretrainOptions o;
  EXPECT_EQ(o.DownscaleLevel(1), 0);  // off by default, as in the reference
  o.train.num_downscales = 2;
  o.train.resolution_schedule = 100;
  // Steps are 1-based: steps 1..100 at 1/4, 101..200 at 1/2, then full.
  EXPECT_EQ(o.DownscaleLevel(1), 2);
  EXPECT_EQ(o.DownscaleLevel(100), 2);
  EXPECT_EQ(o.DownscaleLevel(101), 1);
  EXPECT_EQ(o.DownscaleLevel(200), 1);
  EXPECT_EQ(o.DownscaleLevel(201), 0);
  EXPECT_EQ(o.DownscaleLevel(100000), 0);
}

// A coarse pixel must average exactly the fine block whose centre it samples
// under the rasterizer's convention (pixel (i, j) at mean2d = f x/z + c - 0.5).
TEST(DownsampleViewTest, AveragesBlocksAndKeepsRaysThroughBlockCentres) {
  splat::RasterCamera cam;
  cam.width = 13;  // odd: the last column and row are dropped
  cam.height = 9;
  cam.fx = 11.0;
  cam.fy = 12.5;
  cam.cx = 6.3;
  cam.cy = 4.1;
  fitting::ViewImage img;
  img.width = cam.width;
  img.height = cam.height;
  img.rgb.resize(3 * 13 * 9);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < 9; ++y)
      for (int x = 0; x < 13; ++x) img.rgb[(c * 9 + y) * 13 + x] = float(x + 100 * y + 10000 * c);
  for (int level : {0, 1, 2}) {
    splat::RasterCamera cc;
    fitting::ViewImage ci;
    fitting::DownsampleView(cam, img, level, &cc, &ci);
    const int f = 1 << level;
    ASSERT_EQ(cc.width, 13 / f);
    ASSERT_EQ(cc.height, 9 / f);
    ASSERT_EQ(ci.width, cc.width);
    ASSERT_EQ(ci.rgb.size(), size_t(3) * cc.width * cc.height);
    for (int c = 0; c < 3; ++c) {
      for (int y = 0; y < cc.height; ++y) {
        for (int x = 0; x < cc.width; ++x) {
          // Mean fine pixel index of the block: f x + (f - 1) / 2.
          const double bx = f * x + (f - 1) / 2.0, by = f * y + (f - 1) / 2.0;
          EXPECT_NEAR(ci.rgb[(c * cc.height + y) * cc.width + x], bx + 100 * by + 10000 * c, 1e-3);
          // The ray of coarse pixel (x, y) equals the fine ray through (bx, by).
          EXPECT_NEAR((x + 0.5 - cc.cx) / cc.fx, (bx + 0.5 - cam.cx) / cam.fx, 1e-12);
          EXPECT_NEAR((y + 0.5 - cc.cy) / cc.fy, (by + 0.5 - cam.cy) / cam.fy, 1e-12);
        }
      }
    }
  }
}

}  // namespace
}  // namespace carf::gs_train
