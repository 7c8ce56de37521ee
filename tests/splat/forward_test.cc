// The tiled, vectorised forward pass against the per-pixel reference, and the
// conventions of docs/rasterizer.md pinned on hand-computed cases.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "carf/core/device.h"
#include "carf/core/error.h"
#include "carf/splat/math/compositing.h"
#include "carf/splat/device_raster.h"
#include "carf/splat/device_weights.h"
#include "carf/splat/rasterizer.h"
#include "cpu/cpu_rasterizer.h"
#include "reference_rasterizer.h"
#include "kernel_switches.h"
#include "test_scenes.h"

namespace carf::splat {
namespace {

using testing::RandomScene;
using testing::ReferenceRasterize;
using testing::SceneOptions;
using testing::TestCamera;

template <typename A, typename B>
double MaxAbsDiff(const A& a, const B& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, std::abs(double(a[i]) - double(b[i])));
  return m;
}

void ExpectMatchesReference(const RasterInputs<float>& in, const RasterCamera& cam, const std::vector<double>& bg) {
  RasterOptions opt;
  opt.background = bg;
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(in, cam, opt, &ctx, &out);
  const auto ref = ReferenceRasterize(in, cam, bg);
  EXPECT_EQ(out.radii, ref.radii);
  EXPECT_LT(MaxAbsDiff(out.image, ref.image), 1e-5);
  EXPECT_LT(MaxAbsDiff(out.alpha, ref.alpha), 1e-5);
  // Depth is z-weighted (z up to 6): compare relative to the depth range.
  EXPECT_LT(MaxAbsDiff(out.depth, ref.depth), 1e-5 * 6);
}

TEST(RasterForward, RgbMatchesReferenceOnRandomScenes) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const RasterCamera cam = TestCamera(83 + seed * 20, 61 + seed * 11);
    SceneOptions o;
    o.num = 400;
    o.spread = 1.2;  // some Gaussians off-screen and in the EWA clamp zone
    const GaussianSet g = RandomScene(cam, o, seed);
    SCOPED_TRACE(seed);
    ExpectMatchesReference(ShInputs(g), cam, {0.2, 0.5, 0.9});
  }
}

TEST(RasterForward, AllShDegreesMatchReference) {
  const RasterCamera cam = TestCamera(64, 48);
  for (int degree = 0; degree <= 3; ++degree) {
    SceneOptions o;
    o.num = 150;
    o.sh_degree = degree;
    const GaussianSet g = RandomScene(cam, o, 10 + degree);
    SCOPED_TRACE(degree);
    ExpectMatchesReference(ShInputs(g), cam, {});
  }
}

TEST(RasterForward, FeatureChannelsMatchReferenceForEveryWidth) {
  const RasterCamera cam = TestCamera(70, 50);
  for (int C : {1, 2, 3, 5, 16, 32}) {
    SceneOptions o;
    o.num = 200;
    o.num_extra = C;
    const GaussianSet g = RandomScene(cam, o, 100 + C);
    SCOPED_TRACE(C);
    ExpectMatchesReference(ExtraInputs(g), cam, {});
  }
}

// Large and elongated Gaussians cover many segments of many tiles: the
// kernels' factored alpha (tile_kernels.h) evaluates most of them, the
// exponent form the rest (and all of them with the factored form off). Both
// must match the per-pixel reference, and each other closely.
TEST(RasterForward, FactoredAlphaMatchesReferenceOnLargeGaussians) {
  const RasterCamera cam = TestCamera(160, 120);
  double worst_pair = 0;
  for (unsigned seed : {3u, 4u, 5u}) {
    SceneOptions o;
    o.num = 150;
    o.min_log_scale = -3.0;
    o.max_log_scale = -0.8;  // up to tens of pixels, aspect ratios up to 10
    o.min_opacity = 0.02;
    const GaussianSet g = RandomScene(cam, o, seed);
    const std::vector<double> bg = {0.3, 0.1, 0.6};
    RasterOptions opt;
    opt.background = bg;
    RasterOutput<float> fact, expo;
    RasterContext<float> ctx;
    RasterizeForward(ShInputs(g), cam, opt, &ctx, &fact);
    {
      const testing::FactoredAlphaScope off(false);
      RasterizeForward(ShInputs(g), cam, opt, &ctx, &expo);
    }
    const auto ref = ReferenceRasterize(ShInputs(g), cam, bg);
    EXPECT_LT(MaxAbsDiff(fact.image, ref.image), 1e-5) << "seed " << seed;
    EXPECT_LT(MaxAbsDiff(fact.alpha, ref.alpha), 1e-5) << "seed " << seed;
    EXPECT_LT(MaxAbsDiff(expo.image, ref.image), 1e-5) << "seed " << seed;
    worst_pair = std::max(worst_pair, MaxAbsDiff(fact.image, expo.image));
    // The two forms do differ (the factored one is in use).
    EXPECT_GT(MaxAbsDiff(fact.image, expo.image), 0.0) << "seed " << seed;
  }
  RecordProperty("worst_factored_vs_exponent", std::to_string(worst_pair));
  std::printf("factored vs exponent form: max abs image difference %.3g\n", worst_pair);
}

TEST(RasterForward, OpaqueStacksStopEarlyLikeTheReference) {
  // Many nearly opaque, large Gaussians: every pixel hits the T < 1e-4 stop.
  const RasterCamera cam = TestCamera(48, 40);
  SceneOptions o;
  o.num = 300;
  o.min_log_scale = -1.5;
  o.max_log_scale = -0.5;
  o.min_opacity = 0.9;
  o.max_opacity = 0.999;  // also exercises the 0.99 clamp
  const GaussianSet g = RandomScene(cam, o, 7);
  ExpectMatchesReference(ShInputs(g), cam, {1, 1, 1});
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(ShInputs(g), cam, {}, &ctx, &out);
  // The stop rule keeps T >= 1e-4: alpha never exceeds 1 - 1e-4.
  float max_alpha = 0;
  for (float a : out.alpha) max_alpha = std::max(max_alpha, a);
  EXPECT_GT(max_alpha, 0.999f);
  EXPECT_LE(max_alpha, 1.0f - 1e-4f + 1e-7f);
}

TEST(RasterForward, ConventionsOnASingleGaussian) {
  // One isotropic Gaussian on the optical axis of a centred camera at depth 4.
  RasterCamera cam;
  cam.width = 64;
  cam.height = 64;
  cam.fx = cam.fy = 80;
  cam.cx = cam.cy = 32;  // COLMAP principal point: image centre
  GaussianSet g;
  g.sh_degree = 0;
  g.Resize(1);
  const double sigma = 0.1, z = 4.0;
  g.means = {0, 0, float(z)};
  g.log_scales = {float(std::log(sigma)), float(std::log(sigma)), float(std::log(sigma))};
  g.logit_opacities = {0.0f};  // opacity 0.5
  g.sh = {1.0f, 0.0f, -3.0f};   // rgb = C0 * sh + 0.5, blue clamps to 0
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(ShInputs(g), cam, {}, &ctx, &out);
  // Mean at fx*0/z + cx - 0.5 = 31.5: pixels 31 and 32 are symmetric.
  EXPECT_FLOAT_EQ(ctx.mean2d[0], 31.5f);
  EXPECT_FLOAT_EQ(ctx.mean2d[1], 31.5f);
  // Radius = ceil(3 sqrt((f sigma / z)^2 + 0.3)).
  const double var = std::pow(80 * sigma / z, 2) + 0.3;
  EXPECT_EQ(out.radii[0], int(std::ceil(3 * std::sqrt(var))));
  const int W = 64;
  const double d2 = 0.5 * 0.5 * 2;  // pixel (31, 31) is at offset (-0.5, -0.5)
  const double alpha = 0.5 * std::exp(-0.5 * d2 / var);
  const double red = 0.28209479177387814 * 1.0 + 0.5;
  EXPECT_NEAR(out.image[31 * W + 31], red * alpha, 1e-6);
  EXPECT_NEAR(out.image[31 * W + 32], out.image[32 * W + 31], 1e-7);
  EXPECT_NEAR(out.image[W * W + 31 * W + 31], 0.5 * alpha, 1e-6);  // green: C0*0 + 0.5
  EXPECT_EQ(out.image[2 * W * W + 31 * W + 31], 0.0f);             // clamped blue
  EXPECT_NEAR(out.alpha[31 * W + 31], alpha, 1e-6);
  EXPECT_NEAR(out.depth[31 * W + 31], z * alpha, 1e-5);
  // A pixel where alpha < 1/255 stays empty: distance where 0.5 exp(-r^2/2var) < 1/255.
  const double r_cut = std::sqrt(-2 * var * std::log((1.0 / 255) / 0.5));
  const int far = 32 + int(std::ceil(r_cut)) + 1;
  ASSERT_LT(far, W);
  EXPECT_EQ(out.alpha[31 * W + far], 0.0f);
}

TEST(RasterForward, ReusedContextGivesIdenticalResults) {
  const RasterCamera cam = TestCamera(90, 70);
  SceneOptions o;
  o.num = 300;
  const GaussianSet a = RandomScene(cam, o, 21), b = RandomScene(cam, o, 22);
  RasterContext<float> ctx, fresh;
  RasterOutput<float> out1, out2;
  RasterizeForward(ShInputs(a), cam, {}, &ctx, &out1);
  RasterizeForward(ShInputs(b), cam, {}, &ctx, &out1);
  RasterizeForward(ShInputs(b), cam, {}, &fresh, &out2);
  EXPECT_EQ(out1.image, out2.image);
  EXPECT_EQ(out1.depth, out2.depth);
}

// render_depth = false: no depth output, the same image and alpha bit for
// bit (C = 1, 3 and the generic width), and the same gradients, a depth
// gradient included (the backward does not read the rendered depth).
TEST(RasterForward, WithoutDepthTheRestIsUnchanged) {
  const RasterCamera cam = TestCamera(70, 53);
  SceneOptions o;
  o.num = 500;
  o.num_extra = 5;
  const GaussianSet g = RandomScene(cam, o, 23);
  struct Case {
    RasterInputs<float> in;
    int C;
  };
  for (const Case& c : {Case{ShInputs(g), 3}, Case{FeatureInputs(g, g.extra.data(), 1), 1}, Case{ExtraInputs(g), 5}}) {
    SCOPED_TRACE(c.C);
    RasterOptions with, without;
    without.render_depth = false;
    RasterContext<float> ca, cb;
    RasterOutput<float> a, b;
    RasterizeForward(c.in, cam, with, &ca, &a);
    RasterizeForward(c.in, cam, without, &cb, &b);
    EXPECT_EQ(a.depth.size(), static_cast<size_t>(cam.width) * cam.height);
    EXPECT_TRUE(b.depth.empty());
    EXPECT_EQ(a.image, b.image);
    EXPECT_EQ(a.alpha, b.alpha);
    EXPECT_EQ(a.radii, b.radii);
    double depth_sum = 0;
    for (float v : a.depth) depth_sum += v;
    EXPECT_GT(depth_sum, 0.0);
    const size_t plane = static_cast<size_t>(cam.width) * cam.height;
    std::vector<float> gi(plane * c.C), gd(plane);
    for (size_t i = 0; i < gi.size(); ++i) gi[i] = std::sin(0.37 * i);
    for (size_t i = 0; i < gd.size(); ++i) gd[i] = std::cos(0.21 * i);
    RasterGradients<float> ga, gb;
    RasterizeBackward(c.in, cam, with, {gi.data(), gd.data(), nullptr}, &ca, &ga);
    RasterizeBackward(c.in, cam, without, {gi.data(), gd.data(), nullptr}, &cb, &gb);
    EXPECT_EQ(ga.means, gb.means);
    EXPECT_EQ(ga.means2d, gb.means2d);
    EXPECT_EQ(ga.log_scales, gb.log_scales);
    EXPECT_EQ(ga.rotations, gb.rotations);
    EXPECT_EQ(ga.logit_opacities, gb.logit_opacities);
    EXPECT_EQ(ga.sh, gb.sh);
    EXPECT_EQ(ga.features, gb.features);
  }
}

TEST(RasterForward, RejectsBadInputs) {
  const RasterCamera cam = TestCamera(32, 32);
  SceneOptions o;
  o.num = 5;
  o.num_extra = 3;
  const GaussianSet g = RandomScene(cam, o, 1);
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterOptions opt;
  opt.background = {1, 2};  // wrong size
  EXPECT_THROW(RasterizeForward(ShInputs(g), cam, opt, &ctx, &out), InputError);
  RasterInputs<float> both = ShInputs(g);
  both.features = g.extra.data();
  both.num_features = 3;
  EXPECT_THROW(RasterizeForward(both, cam, {}, &ctx, &out), InputError);
  EXPECT_THROW(RasterizeForward(FeatureInputs(g, g.extra.data(), 33), cam, {}, &ctx, &out), InputError);
  RasterCamera bad = cam;
  bad.fx = 0;
  EXPECT_THROW(RasterizeForward(ShInputs(g), bad, {}, &ctx, &out), InputError);
  opt.background.clear();
  opt.device = RasterDevice::kCuda;  // refused without a backend or a device (cuda_parity_test.cc has the rest)
  if (CudaDeviceCount() == 0) EXPECT_THROW(RasterizeForward(ShInputs(g), cam, opt, &ctx, &out), InputError);
  if (!DeviceRasterAvailable()) {
    DeviceRasterOutput device;
    EXPECT_THROW(RasterizeForwardOnDevice(ShInputs(g), cam, {}, &ctx, &device), InputError);
    DeviceCompositingWeights weights;
    EXPECT_THROW(CaptureCompositingWeightsOnDevice(ctx, &weights), InputError);
  }
}

// --device, one rule for every executable: cpu always; auto the GPU only
// where the rasterizer can use one; cuda or a bad name refused otherwise.
TEST(RasterizerTest, TheDeviceFlagResolvesByOneRule) {
  EXPECT_EQ(ResolveRasterDevice("cpu"), RasterDevice::kCpu);
  EXPECT_EQ(ResolveRasterDevice("auto"), DeviceRasterAvailable() ? RasterDevice::kCuda : RasterDevice::kCpu);
  if (DeviceRasterAvailable()) {
    EXPECT_EQ(ResolveRasterDevice("cuda"), RasterDevice::kCuda);
  } else {
    EXPECT_THROW(ResolveRasterDevice("cuda"), InputError);
  }
  EXPECT_THROW(ResolveRasterDevice("gpu"), InputError);
}

}  // namespace
}  // namespace carf::splat
