// Edge cases: Gaussians behind the camera or on the near plane, on tile
// borders, huge and degenerate covariances, zero opacity, empty scenes.
#include <gtest/gtest.h>

#include <cmath>

#include "carf/splat/rasterizer.h"
#include "gradient_check.h"
#include "reference_rasterizer.h"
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
using testing::ReferenceRasterize;
using testing::SceneOptions;
using testing::TestCamera;
using testing::WorldFromCamera;

struct Rendered {
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterGradients<float> grads;
};

Rendered RenderWithGrads(const GaussianSet& g, const RasterCamera& cam, const RasterOptions& opt) {
  Rendered r;
  RasterizeForward(ShInputs(g), cam, opt, &r.ctx, &r.out);
  std::vector<float> w(r.out.image.size(), 1.0f), wd(r.out.depth.size(), 0.1f), wa(r.out.alpha.size(), 1.0f);
  RasterizeBackward(ShInputs(g), cam, opt, {w.data(), wd.data(), wa.data()}, &r.ctx, &r.grads);
  return r;
}

bool AllFinite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

void ExpectGaussianHasNoGradient(const RasterGradients<float>& g, size_t i, int K) {
  for (int a = 0; a < 3; ++a) EXPECT_EQ(g.means[i * 3 + a], 0.0f);
  for (int a = 0; a < 3; ++a) EXPECT_EQ(g.log_scales[i * 3 + a], 0.0f);
  for (int a = 0; a < 4; ++a) EXPECT_EQ(g.rotations[i * 4 + a], 0.0f);
  for (int a = 0; a < 2; ++a) EXPECT_EQ(g.means2d[i * 2 + a], 0.0f);
  EXPECT_EQ(g.logit_opacities[i], 0.0f);
  for (int k = 0; k < K * 3; ++k) EXPECT_EQ(g.sh[i * K * 3 + k], 0.0f);
}

double MaxDiff(const std::vector<float>& a, const std::vector<float>& b) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(double(a[i]) - double(b[i])));
  return m;
}

TEST(RasterEdgeCases, EmptySceneRendersTheBackground) {
  const RasterCamera cam = TestCamera(37, 21);
  GaussianSet g;
  g.sh_degree = 3;
  RasterOptions opt;
  opt.background = {0.25, 0.5, 1.0};
  const Rendered r = RenderWithGrads(g, cam, opt);
  ASSERT_EQ(r.out.image.size(), 3u * 37 * 21);
  for (int c = 0; c < 3; ++c)
    for (int p = 0; p < 37 * 21; ++p) EXPECT_EQ(r.out.image[c * 37 * 21 + p], float(opt.background[c]));
  for (float a : r.out.alpha) EXPECT_EQ(a, 0.0f);
  for (float d : r.out.depth) EXPECT_EQ(d, 0.0f);
  EXPECT_TRUE(r.grads.means.empty());
  EXPECT_TRUE(r.out.radii.empty());
}

TEST(RasterEdgeCases, BehindCameraAndNearPlaneAreCulled) {
  // Identity pose, so camera z is exactly the stored float.
  RasterCamera cam = TestCamera(64, 48);
  cam.cam_from_world_rotation = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  cam.cam_from_world_translation = {0, 0, 0};
  SceneOptions o;
  o.num = 60;
  GaussianSet base = RandomScene(cam, o, 3);
  GaussianSet g = base;
  g.Resize(base.size() + 4);
  const int K = g.num_sh_coeffs();
  // Behind, at the near plane exactly (culled: z <= 0.2), just beyond it, far behind.
  const double zs[4] = {-1.0, 0.2, 0.2001, -50.0};
  for (int j = 0; j < 4; ++j) {
    const size_t i = base.size() + j;
    const double xc[3] = {0.01, -0.01, zs[j]};
    WorldFromCamera(cam, xc, &g.means[i * 3]);
    g.log_scales[i * 3] = g.log_scales[i * 3 + 1] = g.log_scales[i * 3 + 2] = -4.0f;
    g.logit_opacities[i] = 2.0f;
    g.sh[i * K * 3] = 1.0f;
  }
  const Rendered r = RenderWithGrads(g, cam, {});
  EXPECT_EQ(r.out.radii[base.size() + 0], 0);
  EXPECT_EQ(r.out.radii[base.size() + 1], 0);  // z <= 0.2 is culled
  EXPECT_GT(r.out.radii[base.size() + 2], 0);
  EXPECT_EQ(r.out.radii[base.size() + 3], 0);
  for (size_t i : {base.size(), base.size() + 1, base.size() + 3}) ExpectGaussianHasNoGradient(r.grads, i, K);
  // Culled Gaussians change nothing.
  GaussianSet only_front = g;
  only_front.logit_opacities[base.size() + 1] = -1000.0f;
  only_front.logit_opacities[base.size() + 2] = -1000.0f;
  const Rendered front = RenderWithGrads(only_front, cam, {});
  const Rendered reference_base = RenderWithGrads(base, cam, {});
  EXPECT_EQ(front.out.image, reference_base.out.image);
  const auto ref = ReferenceRasterize(ShInputs(g), cam, {});
  EXPECT_EQ(r.out.radii, ref.radii);
  EXPECT_LT(MaxDiff(r.out.image, ref.image), 1e-5);
}

TEST(RasterEdgeCases, ZeroOpacityContributesNothingAndGetsNoGradient) {
  const RasterCamera cam = TestCamera(64, 48);
  SceneOptions o;
  o.num = 50;
  GaussianSet g = RandomScene(cam, o, 4);
  const GaussianSet without = g;
  g.Resize(g.size() + 1);
  const size_t i = g.size() - 1;
  const double xc[3] = {0, 0, 3};
  WorldFromCamera(cam, xc, &g.means[i * 3]);
  g.log_scales[i * 3] = g.log_scales[i * 3 + 1] = g.log_scales[i * 3 + 2] = -1.0f;
  g.logit_opacities[i] = -std::numeric_limits<float>::infinity();  // opacity exactly 0
  const Rendered r = RenderWithGrads(g, cam, {});
  const Rendered w = RenderWithGrads(without, cam, {});
  EXPECT_GT(r.out.radii[i], 0);  // projected, but never composited
  EXPECT_EQ(r.out.image, w.out.image);
  ExpectGaussianHasNoGradient(r.grads, i, g.num_sh_coeffs());
  EXPECT_TRUE(AllFinite(r.grads.means));
}

TEST(RasterEdgeCases, TileBordersMatchReferenceAndDifferentiate) {
  // Small Gaussians centred on and around tile borders (x, y = 16, 32).
  const RasterCamera cam = TestCamera(48, 48, 48);
  GaussianSet g;
  g.sh_degree = 1;
  const double pix[][2] = {{15.5, 15.5}, {16.0, 20.0}, {31.99, 32.01}, {32.0, 8.0}, {8.0, 16.0}, {47.9, 47.9}};
  g.Resize(6);
  for (int i = 0; i < 6; ++i) {
    const double z = 3.0 + 0.1 * i;
    // Pixel -> camera ray through the rasterizer's convention mean2d = f x/z + c - 0.5.
    const double xc[3] = {(pix[i][0] + 0.5 - cam.cx) / cam.fx * z, (pix[i][1] + 0.5 - cam.cy) / cam.fy * z, z};
    WorldFromCamera(cam, xc, &g.means[i * 3]);
    g.log_scales[i * 3] = -2.8f;
    g.log_scales[i * 3 + 1] = -2.6f;
    g.log_scales[i * 3 + 2] = -2.7f;
    g.rotations[i * 4 + 1] = 0.3f * i;
    g.logit_opacities[i] = -1.0f;
    for (int k = 0; k < 12; ++k) g.sh[i * 12 + k] = 0.2f + 0.05f * k;
  }
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(ShInputs(g), cam, {}, &ctx, &out);
  const auto ref = ReferenceRasterize(ShInputs(g), cam, {});
  EXPECT_LT(MaxDiff(out.image, ref.image), 1e-5);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(ctx.mean2d[i * 2], pix[i][0], 1e-3);
    EXPECT_GE(ctx.rects[i * 4 + 2] - ctx.rects[i * 4], 1);
  }
  // Straddling Gaussians touch two tiles per axis.
  EXPECT_EQ(ctx.rects[0 * 4 + 2] - ctx.rects[0 * 4 + 0], 2);
  DoubleScene scene(g);
  const LossWeights w(3, cam.width, cam.height, 5);
  RasterContext<double> cd;
  RasterOutput<double> od;
  RasterGradients<double> gd;
  RasterizeForward(scene.Inputs(true), cam, {}, &cd, &od);
  RasterizeBackward(scene.Inputs(true), cam, {}, w.Grads(), &cd, &gd);
  auto loss = [&]() { return testing::Loss(scene.Inputs(true), cam, {}, w); };
  CheckStats stats;
  CheckParameter("means", &scene.means, gd.means, AllIndices(scene.means.size()), loss, 1e-6 * MaxAbs(gd.means),
                 &stats);
  EXPECT_EQ(stats.failed, 0);
  EXPECT_GE(stats.compared, 16);
}

TEST(RasterEdgeCases, HugeCovarianceCoversTheImage) {
  const RasterCamera cam = TestCamera(64, 48);
  GaussianSet g;
  g.sh_degree = 0;
  g.Resize(2);
  const double xc0[3] = {0.1, 0.0, 3.0}, xc1[3] = {-0.2, 0.1, 5.0};
  WorldFromCamera(cam, xc0, &g.means[0]);
  WorldFromCamera(cam, xc1, &g.means[3]);
  for (int a = 0; a < 3; ++a) g.log_scales[a] = 3.0f;  // sigma 20 at 3 m: radius in the thousands
  g.log_scales[3] = 2.0f;
  g.log_scales[4] = -6.0f;  // a huge, flat needle
  g.log_scales[5] = 0.5f;
  g.rotations = {1, 0, 0, 0, 0.9f, 0.3f, 0.1f, 0.2f};
  g.logit_opacities = {-2.0f, 0.5f};
  g.sh = {1, 0.5f, -0.5f, 0.2f, 0.2f, 0.2f};
  const Rendered r = RenderWithGrads(g, cam, {});
  EXPECT_GT(r.out.radii[0], 1000);
  EXPECT_EQ(r.ctx.rects[0], 0);
  EXPECT_EQ(r.ctx.rects[2], r.ctx.tiles_x);  // clamped to the grid
  const auto ref = ReferenceRasterize(ShInputs(g), cam, {});
  EXPECT_LT(MaxDiff(r.out.image, ref.image), 1e-5);
  EXPECT_GT(*std::min_element(r.out.alpha.begin(), r.out.alpha.end()), 0.05f);
  EXPECT_TRUE(AllFinite(r.grads.means));
  EXPECT_TRUE(AllFinite(r.grads.log_scales));
  EXPECT_TRUE(AllFinite(r.grads.rotations));
}

TEST(RasterEdgeCases, DegenerateCovariancesStayFinite) {
  const RasterCamera cam = TestCamera(40, 40);
  GaussianSet g;
  g.sh_degree = 0;
  g.Resize(3);
  const double xc[3][3] = {{0, 0, 3}, {0.3, 0.2, 3}, {-0.3, -0.2, 3}};
  for (int i = 0; i < 3; ++i) WorldFromCamera(cam, xc[i], &g.means[i * 3]);
  // A point (all scales ~0): the 0.3 px dilation alone gives it a footprint.
  for (int a = 0; a < 3; ++a) g.log_scales[a] = -40.0f;
  // A flat disc (one scale ~0) and a zero quaternion (treated as identity).
  g.log_scales[3] = -2;
  g.log_scales[4] = -2;
  g.log_scales[5] = -40;
  g.log_scales[6] = g.log_scales[7] = g.log_scales[8] = -2.5f;
  g.rotations = {1, 0, 0, 0, 0.6f, 0.8f, 0, 0, 0, 0, 0, 0};
  g.logit_opacities = {3, 0, 0};
  g.sh = {1, 1, 1, 1, 1, 1, 1, 1, 1};
  const Rendered r = RenderWithGrads(g, cam, {});
  // The point: cov2 = 0.3 I; with the reference's floor of 0.1 under the
  // discriminant, lambda_max = 0.3 + sqrt(0.1) and radius = ceil(3 * 0.785) = 3.
  EXPECT_EQ(r.out.radii[0], 3);
  EXPECT_NEAR(r.ctx.conic_opacity[0], 1 / 0.3, 1e-3);
  EXPECT_GT(r.out.radii[2], 0);
  const auto ref = ReferenceRasterize(ShInputs(g), cam, {});
  EXPECT_LT(MaxDiff(r.out.image, ref.image), 1e-5);
  for (const auto* v : {&r.grads.means, &r.grads.log_scales, &r.grads.rotations, &r.grads.logit_opacities,
                        &r.grads.sh, &r.grads.means2d})
    EXPECT_TRUE(AllFinite(*v));
}

TEST(RasterEdgeCases, ClampedShChannelHasNoGradient) {
  const RasterCamera cam = TestCamera(32, 32);
  GaussianSet g;
  g.sh_degree = 1;
  g.Resize(1);
  const double xc[3] = {0, 0, 3};
  WorldFromCamera(cam, xc, &g.means[0]);
  g.log_scales = {-2, -2, -2};
  g.logit_opacities = {0};
  // Red bright, green exactly clamped (C0 * -4 + 0.5 < 0), blue bright.
  g.sh = {1, -4, 1, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f};
  const Rendered r = RenderWithGrads(g, cam, {});
  for (int k = 0; k < 4; ++k) {
    EXPECT_NE(r.grads.sh[k * 3 + 0], 0.0f);
    EXPECT_EQ(r.grads.sh[k * 3 + 1], 0.0f);
  }
  for (int p = 0; p < 32 * 32; ++p) EXPECT_EQ(r.out.image[32 * 32 + p], 0.0f);
}

}  // namespace
}  // namespace carf::splat

namespace carf::splat {
namespace {

// The backward accumulates per-Gaussian sums in per-band buffers whose tile
// assignment is fixed, so repeated runs give bit-identical gradients however
// the pool schedules the bands (training resume relies on this).
TEST(RasterDeterminism, RepeatedBackwardIsBitIdentical) {
  const RasterCamera cam = TestCamera(256, 192);
  SceneOptions o;
  o.num = 3000;
  const GaussianSet g = RandomScene(cam, o, 99);
  const Rendered first = RenderWithGrads(g, cam, {});
  for (int run = 0; run < 8; ++run) {
    const Rendered again = RenderWithGrads(g, cam, {});
    ASSERT_EQ(again.grads.means, first.grads.means) << "run " << run;
    ASSERT_EQ(again.grads.sh, first.grads.sh) << "run " << run;
    ASSERT_EQ(again.grads.logit_opacities, first.grads.logit_opacities) << "run " << run;
    ASSERT_EQ(again.grads.means2d, first.grads.means2d) << "run " << run;
  }
}

// Big enough (> 8k binned Gaussians) for the binning to scatter in parallel
// chunks: every tile list must hold exactly the Gaussians whose bin rectangle
// covers the tile, in increasing depth rank, and the ranks must sort by depth.
TEST(RasterBinning, TileListsAreCompleteAndDepthOrdered) {
  const RasterCamera cam = TestCamera(192, 160);
  SceneOptions o;
  o.num = 20000;
  const GaussianSet g = RandomScene(cam, o, 7);
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterOptions opt;
  opt.background = {0, 0, 0};
  RasterizeForward(ShInputs(g), cam, opt, &ctx, &out);
  const size_t ranks = ctx.sorted_ids.size();
  ASSERT_GT(ranks, 8192u);
  for (size_t r = 1; r < ranks; ++r) ASSERT_LE(ctx.depths[ctx.sorted_ids[r - 1]], ctx.depths[ctx.sorted_ids[r]]);
  const int tiles = ctx.tiles_x * ctx.tiles_y;
  std::vector<std::vector<uint32_t>> expected(tiles);
  for (uint32_t r = 0; r < ranks; ++r) {
    const int* b = &ctx.bin_rects[ctx.sorted_ids[r] * 4];
    for (int ty = b[1]; ty < b[3]; ++ty)
      for (int tx = b[0]; tx < b[2]; ++tx) expected[ty * ctx.tiles_x + tx].push_back(r);
  }
  ASSERT_EQ(ctx.tile_ranges.size(), size_t(tiles) + 1);
  for (int t = 0; t < tiles; ++t) {
    const std::vector<uint32_t> got(ctx.tile_lists.begin() + ctx.tile_ranges[t],
                                    ctx.tile_lists.begin() + ctx.tile_ranges[t + 1]);
    ASSERT_EQ(got, expected[t]) << "tile " << t;
  }
}

}  // namespace
}  // namespace carf::splat
