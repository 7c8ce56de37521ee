// The backward pass against finite differences in double precision, for
// every input of every Gaussian, and the float path against the double path.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

#include "carf/splat/rasterizer.h"
#include "cpu/cpu_rasterizer.h"
#include "gradient_check.h"
#include "kernel_switches.h"
#include "test_scenes.h"

namespace carf::splat {
namespace {

using testing::AllIndices;
using testing::CheckParameter;
using testing::CheckStats;
using testing::DoubleScene;
using testing::LossWeights;
using testing::MaxAbs;
using testing::RandomScene;
using testing::SceneOptions;
using testing::TestCamera;
using testing::WorldFromCamera;

// Opacities <= 0.3 keep alpha below 1/255 at the 3-sigma tile cut-off, so
// moving a rectangle's edge changes nothing (no discontinuity there).
SceneOptions SmoothScene(int num) {
  SceneOptions o;
  o.num = num;
  o.min_depth = 2.0;
  o.max_depth = 4.0;
  o.min_log_scale = -2.6;
  o.max_log_scale = -1.6;
  o.min_opacity = 0.05;
  o.max_opacity = 0.3;
  o.sh_rest = 0.2;
  return o;
}

// Checks every parameter array of `scene` and returns the statistics.
CheckStats CheckAll(DoubleScene& scene, bool use_sh, const RasterCamera& cam, const RasterOptions& opt,
                    const LossWeights& w) {
  RasterContext<double> ctx;
  RasterOutput<double> out;
  RasterGradients<double> grads;
  const RasterInputs<double> in = scene.Inputs(use_sh);
  RasterizeForward(in, cam, opt, &ctx, &out);
  RasterizeBackward(in, cam, opt, w.Grads(), &ctx, &grads);
  auto loss = [&]() { return testing::Loss(scene.Inputs(use_sh), cam, opt, w); };
  double scale = std::max({MaxAbs(grads.means), MaxAbs(grads.log_scales), MaxAbs(grads.rotations),
                           MaxAbs(grads.logit_opacities), MaxAbs(grads.sh), MaxAbs(grads.features)});
  EXPECT_GT(scale, 0.0);
  const double floor = 1e-6 * scale;
  CheckStats stats;
  CheckParameter("means", &scene.means, grads.means, AllIndices(scene.means.size()), loss, floor, &stats);
  CheckParameter("log_scales", &scene.log_scales, grads.log_scales, AllIndices(scene.log_scales.size()), loss, floor,
                 &stats);
  CheckParameter("rotations", &scene.rotations, grads.rotations, AllIndices(scene.rotations.size()), loss, floor,
                 &stats);
  CheckParameter("logit_opacities", &scene.logit_opacities, grads.logit_opacities,
                 AllIndices(scene.logit_opacities.size()), loss, floor, &stats);
  if (use_sh) {
    CheckParameter("sh", &scene.sh, grads.sh, AllIndices(scene.sh.size()), loss, floor, &stats);
  } else {
    CheckParameter("features", &scene.features, grads.features, AllIndices(scene.features.size()), loss, floor,
                   &stats);
  }
  EXPECT_GT(stats.compared, 0);
  ::testing::Test::RecordProperty("fd_compared", stats.compared);
  ::testing::Test::RecordProperty("fd_skipped", stats.skipped);
  // Discontinuities are rare: a handful of parameters at most.
  EXPECT_LE(stats.skipped, stats.compared / 50 + 2) << stats.skipped << " skipped of " << stats.compared;
  return stats;
}

TEST(RasterBackward, RgbShDegree3MatchesFiniteDifferences) {
  const RasterCamera cam = TestCamera(52, 44, 45);
  GaussianSet g = RandomScene(cam, SmoothScene(20), 5);
  // Unnormalised quaternions: the gradient is for the raw values.
  for (size_t i = 0; i < g.size(); ++i)
    for (int a = 0; a < 4; ++a) g.rotations[i * 4 + a] *= 0.5f + 0.1f * (i % 7);
  DoubleScene scene(g);
  RasterOptions opt;
  opt.background = {0.3, 0.6, 0.1};
  const LossWeights w(3, cam.width, cam.height, 11);
  const CheckStats s = CheckAll(scene, true, cam, opt, w);
  EXPECT_EQ(s.failed, 0);
}

TEST(RasterBackward, LowerShDegreesMatchFiniteDifferences) {
  const RasterCamera cam = TestCamera(40, 36, 40);
  for (int degree : {0, 1, 2}) {
    SceneOptions o = SmoothScene(10);
    o.sh_degree = degree;
    DoubleScene scene(RandomScene(cam, o, 30 + degree));
    // Degree 1 runs without depth and alpha losses (the fused kernel without them).
    const LossWeights w(3, cam.width, cam.height, 12 + degree, false, degree != 1);
    SCOPED_TRACE(degree);
    EXPECT_EQ(CheckAll(scene, true, cam, {}, w).failed, 0);
  }
}

TEST(RasterBackward, FeatureChannelsMatchFiniteDifferences) {
  const RasterCamera cam = TestCamera(40, 36, 40);
  // The templated (C = 1) and the runtime-C path, the latter with and
  // without depth and alpha losses riding along as channels.
  struct Case {
    int C;
    bool depth, alpha;
  };
  for (const Case& k : {Case{1, true, false}, Case{5, false, false}, Case{5, true, true}}) {
    const int C = k.C;
    SceneOptions o = SmoothScene(12);
    o.num_extra = C;
    DoubleScene scene(RandomScene(cam, o, 40 + C));
    const LossWeights w(C, cam.width, cam.height, 20 + C, k.depth, k.alpha);
    SCOPED_TRACE(::testing::Message() << "C " << C << " depth " << k.depth << " alpha " << k.alpha);
    EXPECT_EQ(CheckAll(scene, false, cam, {}, w).failed, 0);
  }
}

TEST(RasterBackward, ClampedEwaJacobianMatchesFiniteDifferences) {
  // Large Gaussians beyond 1.3x the half field of view: the Jacobian's ratios
  // are clamped, yet their splats reach into the image.
  const RasterCamera cam = TestCamera(40, 40, 40);
  SceneOptions o = SmoothScene(8);
  o.spread = 1.6;
  o.min_log_scale = -0.6;
  o.max_log_scale = -0.2;
  GaussianSet g = RandomScene(cam, o, 77);
  // Ratios beyond the limits (about 0.65 here) on both sides of both axes.
  const double placed[4][3] = {{0.8 * 3, 0.1 * 3, 3}, {-0.85 * 3, -0.2 * 3, 3.2}, {0.05 * 3, 0.75 * 3, 2.8},
                               {-0.1 * 3, -0.8 * 3, 3.1}};
  for (int i = 0; i < 4; ++i) WorldFromCamera(cam, placed[i], &g.means[i * 3]);
  DoubleScene scene(g);
  RasterContext<double> ctx;
  RasterOutput<double> out;
  RasterizeForward(scene.Inputs(true), cam, {}, &ctx, &out);
  int clamped_x = 0, clamped_y = 0;
  for (size_t i = 0; i < g.size(); ++i) {
    double tc[3];
    TransformToCamera(ctx.view, &scene.means[i * 3], tc);
    if (ctx.radii[i] > 0 && std::abs(tc[0] / tc[2]) > ctx.view.limit_x) ++clamped_x;
    if (ctx.radii[i] > 0 && std::abs(tc[1] / tc[2]) > ctx.view.limit_y) ++clamped_y;
  }
  ASSERT_GE(clamped_x, 2);
  ASSERT_GE(clamped_y, 2);
  const LossWeights w(3, cam.width, cam.height, 78);
  EXPECT_EQ(CheckAll(scene, true, cam, {}, w).failed, 0);
}

TEST(RasterBackward, ScreenSpaceMeanGradientMatchesFiniteDifferences) {
  // dL/dmean2d is checked by moving the projected means themselves (tile
  // rectangles fixed), through the backend's stages.
  const RasterCamera cam = TestCamera(48, 40, 45);
  DoubleScene scene(RandomScene(cam, SmoothScene(15), 9));
  const RasterInputs<double> in = scene.Inputs(true);
  const LossWeights w(3, cam.width, cam.height, 3);
  RasterContext<double> ctx;
  RasterOutput<double> out;
  RasterGradients<double> grads;
  RasterizeForward(in, cam, {}, &ctx, &out);
  RasterizeBackward(in, cam, {}, w.Grads(), &ctx, &grads);
  const std::vector<double> bg(3, 0.0);
  auto loss = [&]() {
    RasterOutput<double> o;
    RasterContext<double> c = ctx;
    cpu::RenderTilesCpu(c.colors.data(), bg.data(), &c, &o);
    return testing::Dot(o.image, w.image) + testing::Dot(o.depth, w.depth) + testing::Dot(o.alpha, w.alpha);
  };
  CheckStats stats;
  CheckParameter("means2d", &ctx.mean2d, grads.means2d, AllIndices(ctx.mean2d.size()), loss,
                 1e-6 * MaxAbs(grads.means2d), &stats);
  EXPECT_EQ(stats.failed, 0);
  EXPECT_GT(stats.compared, 20);
}

// The largest |x - y| over the largest |y| (infinite when y is all zero).
template <typename A, typename B>
double WorstRelativeToScale(const std::vector<A>& x, const std::vector<B>& y) {
  EXPECT_EQ(x.size(), y.size());
  double scale = 0, worst = 0;
  for (const B& v : y) scale = std::max(scale, std::abs(double(v)));
  if (!(scale > 0)) return std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) worst = std::max(worst, std::abs(double(x[i]) - double(y[i])) / scale);
  return worst;
}

// compare(name, a's array, b's array) for the gradients of SH inputs.
template <typename A, typename B, typename F>
void ForEachShGradient(const RasterGradients<A>& a, const RasterGradients<B>& b, F&& compare) {
  compare("means", a.means, b.means);
  compare("means2d", a.means2d, b.means2d);
  compare("log_scales", a.log_scales, b.log_scales);
  compare("rotations", a.rotations, b.rotations);
  compare("logit_opacities", a.logit_opacities, b.logit_opacities);
  compare("sh", a.sh, b.sh);
}

TEST(RasterBackward, FloatPathAgreesWithDoublePath) {
  const RasterCamera cam = TestCamera(96, 80);
  SceneOptions o;
  o.num = 300;
  const GaussianSet g = RandomScene(cam, o, 123);
  DoubleScene scene(g);
  RasterOptions opt;
  opt.background = {0.1, 0.2, 0.3};
  const LossWeights w(3, cam.width, cam.height, 4);
  RasterContext<double> cd;
  RasterOutput<double> od;
  RasterGradients<double> gd;
  RasterizeForward(scene.Inputs(true), cam, opt, &cd, &od);
  RasterizeBackward(scene.Inputs(true), cam, opt, w.Grads(), &cd, &gd);
  const std::vector<float> wi(w.image.begin(), w.image.end()), wdep(w.depth.begin(), w.depth.end()),
      wa(w.alpha.begin(), w.alpha.end());
  RasterContext<float> cf;
  RasterOutput<float> of;
  RasterGradients<float> gf;
  RasterizeForward(ShInputs(g), cam, opt, &cf, &of);
  RasterizeBackward(ShInputs(g), cam, opt, {wi.data(), wdep.data(), wa.data()}, &cf, &gf);
  ForEachShGradient(gf, gd, [](const char* name, const std::vector<float>& f, const std::vector<double>& d) {
    EXPECT_LT(WorstRelativeToScale(f, d), 2e-3) << name;
  });
}

// The factored alpha of the tile kernels (most entries of large Gaussians)
// against the exponent form (all entries): the same gradients to float
// rounding, for the fused RGB backward, the generic width and the
// channel-only backward (the replay of the forward's weights). The forward
// records the setting, so switching it between a forward and its backward
// changes nothing.
TEST(RasterBackward, FactoredAlphaAgreesWithExponentForm) {
  const RasterCamera cam = TestCamera(120, 90);
  SceneOptions o;
  o.num = 200;
  o.num_extra = 5;
  o.min_log_scale = -3.0;
  o.max_log_scale = -0.8;
  const GaussianSet g = RandomScene(cam, o, 77);
  auto run = [&](const RasterInputs<float>& in, int C, bool factored, bool channels_only, bool flip = true) {
    const LossWeights w(C, cam.width, cam.height, 5);
    const std::vector<float> wi(w.image.begin(), w.image.end()), wd(w.depth.begin(), w.depth.end()),
        wa(w.alpha.begin(), w.alpha.end());
    RasterOptions opt;
    if (C == 3) opt.background = {0.1, 0.5, 0.9};
    opt.channel_grads_only = channels_only;
    RasterContext<float> ctx;
    RasterOutput<float> out;
    RasterGradients<float> grads;
    {
      const testing::FactoredAlphaScope scope(factored);
      RasterizeForward(in, cam, opt, &ctx, &out);
    }
    // The opposite setting now (by default): the backward follows the forward's record.
    const testing::FactoredAlphaScope flipped(flip ? !factored : factored);
    RasterizeBackward(in, cam, opt, {wi.data(), wd.data(), wa.data()}, &ctx, &grads);
    return grads;
  };
  double largest = 0;  // the forms differ somewhere: the factored one is in use
  auto compare = [&](const char* name, const std::vector<float>& x, const std::vector<float>& y) {
    const double worst = WorstRelativeToScale(x, y);
    EXPECT_LT(worst, 1e-4) << name;
    largest = std::max(largest, worst);
  };
  {
    SCOPED_TRACE("RGB");
    const RasterGradients<float> a = run(ShInputs(g), 3, true, false), b = run(ShInputs(g), 3, false, false);
    ForEachShGradient(a, b, compare);
    // Bit for bit the backward of a forward with the switch left alone.
    const RasterGradients<float> same = run(ShInputs(g), 3, true, false, false);
    EXPECT_EQ(0, std::memcmp(same.means.data(), a.means.data(), a.means.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(same.sh.data(), a.sh.data(), a.sh.size() * sizeof(float)));
  }
  {
    SCOPED_TRACE("C = 5");
    const RasterGradients<float> a = run(ExtraInputs(g), 5, true, false), b = run(ExtraInputs(g), 5, false, false);
    compare("means", a.means, b.means);
    compare("logit_opacities", a.logit_opacities, b.logit_opacities);
    compare("features", a.features, b.features);
  }
  {
    SCOPED_TRACE("C = 5, channel gradients only");
    const RasterGradients<float> a = run(ExtraInputs(g), 5, true, true), b = run(ExtraInputs(g), 5, false, true);
    compare("features", a.features, b.features);
  }
  EXPECT_GT(largest, 0.0);
}

// The tile kernels are compiled twice (baseline x86-64 and AVX2 + FMA, picked
// at run time): the same operations in the same order but for the fused
// multiply-adds of the AVX2 build (one rounding instead of two), so the two
// agree to float rounding (measured: at most 2e-6 of each output's largest
// magnitude; an error in either build, e.g. a swapped term, is O(1)).
TEST(RasterBackward, BaselineAndAvx2KernelsAgreeToRounding) {
  if (!cpu::TileKernelsUseAvx2()) GTEST_SKIP() << "the AVX2 kernels are not in use here";
  const RasterCamera cam = TestCamera(100, 70);
  SceneOptions o;
  o.num = 600;
  o.num_extra = 5;
  const GaussianSet g = RandomScene(cam, o, 31);
  struct Run {
    RasterOutput<float> out;
    RasterGradients<float> grads;
  };
  auto run = [&](const RasterInputs<float>& in, int C, bool depth_alpha) {
    const LossWeights w(C, cam.width, cam.height, 9);
    const std::vector<float> wi(w.image.begin(), w.image.end()), wd(w.depth.begin(), w.depth.end()),
        wa(w.alpha.begin(), w.alpha.end());
    RasterOptions opt;
    if (C == 3) opt.background = {0.2, 0.4, 0.6};
    RasterContext<float> ctx;
    Run r;
    RasterizeForward(in, cam, opt, &ctx, &r.out);
    RasterizeBackward(in, cam, opt, {wi.data(), depth_alpha ? wd.data() : nullptr, depth_alpha ? wa.data() : nullptr},
                      &ctx, &r.grads);
    return r;
  };
  auto same = [](const char* name, const std::vector<float>& a, const std::vector<float>& b) {
    ASSERT_EQ(a.size(), b.size()) << name;
    double diff = 0, scale = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      diff = std::max(diff, std::abs(double(a[i]) - b[i]));
      scale = std::max(scale, std::abs(double(b[i])));
    }
    EXPECT_LE(diff, 1e-5 * scale) << name << ": largest difference " << diff << ", largest value " << scale;
  };
  struct Case {
    RasterInputs<float> in;
    int C;
    bool depth_alpha;
  };
  const Case cases[] = {{ShInputs(g), 3, false}, {ShInputs(g), 3, true}, {FeatureInputs(g, g.extra.data(), 1), 1, true},
                        {ExtraInputs(g), 5, true}};
  for (const Case& c : cases) {
    ASSERT_TRUE(cpu::TileKernelsUseAvx2());
    const Run fast = run(c.in, c.C, c.depth_alpha);
    Run base;
    {
      const testing::EnvScope no_avx2("CARF_SPLAT_NO_AVX2", "1");
      ASSERT_FALSE(cpu::TileKernelsUseAvx2());
      base = run(c.in, c.C, c.depth_alpha);
    }
    SCOPED_TRACE("C = " + std::to_string(c.C) + (c.depth_alpha ? " with depth and alpha losses" : ""));
    same("image", fast.out.image, base.out.image);
    same("depth", fast.out.depth, base.out.depth);
    same("alpha", fast.out.alpha, base.out.alpha);
    same("means", fast.grads.means, base.grads.means);
    same("means2d", fast.grads.means2d, base.grads.means2d);
    same("log_scales", fast.grads.log_scales, base.grads.log_scales);
    same("rotations", fast.grads.rotations, base.grads.rotations);
    same("logit_opacities", fast.grads.logit_opacities, base.grads.logit_opacities);
    same("sh", fast.grads.sh, base.grads.sh);
    same("features", fast.grads.features, base.grads.features);
  }
}

TEST(RasterBackward, ResultDoesNotDependOnThreadScheduling) {
  const RasterCamera cam = TestCamera(128, 96);
  SceneOptions o;
  o.num = 2000;
  const GaussianSet g = RandomScene(cam, o, 8);
  std::vector<float> wi(3 * cam.width * cam.height, 0.5f);
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterGradients<float> a, b;
  RasterizeForward(ShInputs(g), cam, {}, &ctx, &out);
  RasterizeBackward(ShInputs(g), cam, {}, {wi.data(), nullptr, nullptr}, &ctx, &a);
  RasterizeBackward(ShInputs(g), cam, {}, {wi.data(), nullptr, nullptr}, &ctx, &b);
  // Different tile-to-slot assignment may change the summation order of the
  // slots only; per-slot sums are exact repeats, so results agree closely.
  for (size_t i = 0; i < a.means.size(); ++i) EXPECT_NEAR(a.means[i], b.means[i], 1e-4 * (1 + std::abs(a.means[i])));
}

}  // namespace
}  // namespace carf::splat
