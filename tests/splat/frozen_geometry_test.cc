// Frozen geometry (the referring stage): the channel-only backward and the
// captured compositing weights, against the full backward, finite
// differences and the naive reference rasterizer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"
#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"
#include "gradient_check.h"
#include "reference_rasterizer.h"
#include "test_scenes.h"

namespace carf::splat {
namespace {

using testing::RandomScene;
using testing::SceneOptions;
using testing::TestCamera;

std::vector<float> RandomGrad(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

float MaxAbsF(const std::vector<float>& v) {
  float m = 0;
  for (float x : v) m = std::max(m, std::abs(x));
  return m;
}

float MaxDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  float m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// A dense scene with many saturated pixels (so that the stop rule matters)
// and Gaussians on tile borders.
GaussianSet DenseScene(const RasterCamera& cam, int num, int extra, unsigned seed) {
  SceneOptions o;
  o.num = num;
  o.num_extra = extra;
  o.min_log_scale = -3.0;
  o.max_log_scale = -1.2;
  o.max_opacity = 0.99;
  return RandomScene(cam, o, seed);
}

TEST(FrozenGeometry, ChannelOnlyBackwardEqualsTheFullBackwardsChannelGradients) {
  const RasterCamera cam = TestCamera(83, 61);
  for (int C : {1, 3, 5}) {  // templated widths and the runtime width
    for (bool sh : {false, true}) {
      if (sh && C != 3) continue;
      SCOPED_TRACE(::testing::Message() << "C " << C << " sh " << sh);
      const GaussianSet g = DenseScene(cam, 600, C, 11 + C);
      const RasterInputs<float> in = sh ? ShInputs(g) : ExtraInputs(g);
      RasterOptions full;
      if (sh) full.background = {0.2, 0.5, 0.1};
      RasterOptions only = full;
      only.channel_grads_only = true;
      RasterContext<float> ctx;
      RasterOutput<float> out, out2;
      RasterGradients<float> gf, gc;
      const std::vector<float> dimage = RandomGrad(static_cast<size_t>(C) * cam.width * cam.height, 3);
      const std::vector<float> ddepth = RandomGrad(static_cast<size_t>(cam.width) * cam.height, 4);
      RasterizeForward(in, cam, full, &ctx, &out);
      RasterizeBackward(in, cam, full, {dimage.data(), nullptr, nullptr}, &ctx, &gf);
      RasterizeForward(in, cam, only, &ctx, &out2);
      EXPECT_EQ(out.image, out2.image);  // the forward does not change
      // Depth gradients reach only the geometry: ignored.
      RasterizeBackward(in, cam, only, {dimage.data(), ddepth.data(), nullptr}, &ctx, &gc);
      const std::vector<float>& a = sh ? gf.sh : gf.features;
      const std::vector<float>& b = sh ? gc.sh : gc.features;
      ASSERT_EQ(a.size(), b.size());
      const float scale = MaxAbsF(a);
      ASSERT_GT(scale, 0.0f);
      EXPECT_LT(MaxDiff(a, b), 2e-5f * scale);
      EXPECT_TRUE(gc.means.empty() && gc.log_scales.empty() && gc.rotations.empty() && gc.logit_opacities.empty() &&
                  gc.means2d.empty());
      EXPECT_TRUE(sh ? gc.features.empty() : gc.sh.empty());
    }
  }
}

TEST(FrozenGeometry, ChannelOnlyBackwardMatchesFiniteDifferences) {
  const RasterCamera cam = TestCamera(40, 36, 40);
  for (int C : {1, 4}) {
    SceneOptions o;
    o.num = 30;
    o.num_extra = C;
    o.min_depth = 2.0;
    o.max_depth = 4.0;
    o.min_log_scale = -2.6;
    o.max_log_scale = -1.6;
    testing::DoubleScene scene(RandomScene(cam, o, 70 + C));
    const testing::LossWeights w(C, cam.width, cam.height, 9 + C, false, false);
    RasterOptions opt;
    opt.channel_grads_only = true;
    RasterContext<double> ctx;
    RasterOutput<double> out;
    RasterGradients<double> grads;
    RasterizeForward(scene.Inputs(false), cam, opt, &ctx, &out);
    RasterizeBackward(scene.Inputs(false), cam, opt, w.Grads(), &ctx, &grads);
    auto loss = [&]() { return testing::Loss(scene.Inputs(false), cam, opt, w); };
    testing::CheckStats stats;
    // The loss is linear in the features: no discontinuities at all.
    testing::CheckParameter("features", &scene.features, grads.features, testing::AllIndices(scene.features.size()),
                            loss, 1e-9 * testing::MaxAbs(grads.features), &stats);
    EXPECT_GT(stats.compared, 0);
    EXPECT_EQ(stats.failed, 0);
  }
}

TEST(FrozenGeometry, CapturedWeightsReproduceTheReferenceRender) {
  const RasterCamera cam = TestCamera(77, 50);
  for (int C : {1, 3, 6}) {
    SCOPED_TRACE(C);
    const GaussianSet g = DenseScene(cam, 500, C, 30 + C);
    RasterContext<float> ctx;
    RasterOutput<float> out;
    RasterizeForward(ExtraInputs(g), cam, {}, &ctx, &out);
    CompositingWeights w;
    CaptureCompositingWeights(ctx, &w);
    ASSERT_EQ(w.offsets.size(), static_cast<size_t>(cam.width) * cam.height + 1);
    EXPECT_GT(w.num_entries(), static_cast<size_t>(cam.width) * cam.height);  // several Gaussians per pixel
    std::vector<float> image;
    RenderWithWeights(w, g.extra.data(), C, &image);
    EXPECT_LT(MaxDiff(image, out.image), 1e-5f);
    const auto ref = testing::ReferenceRasterize(ExtraInputs(g), cam, {});
    EXPECT_LT(MaxDiff(image, ref.image), 1e-5f);
    // The weights of a pixel sum to its alpha; ids are valid and each
    // Gaussian appears once per pixel.
    for (size_t p = 0; p + 1 < w.offsets.size(); ++p) {
      double sum = 0;
      std::vector<uint32_t> ids(w.ids.begin() + w.offsets[p], w.ids.begin() + w.offsets[p + 1]);
      for (uint64_t j = w.offsets[p]; j < w.offsets[p + 1]; ++j) {
        ASSERT_LT(w.ids[j], g.size());
        ASSERT_GT(w.weights[j], 0.0f);
        sum += w.weights[j];
      }
      EXPECT_NEAR(sum, ref.alpha[p], 1e-5) << "pixel " << p;
      std::sort(ids.begin(), ids.end());
      EXPECT_EQ(std::adjacent_find(ids.begin(), ids.end()), ids.end());
    }
  }
}

TEST(FrozenGeometry, CapturedWeightsBackwardEqualsTheChannelOnlyBackward) {
  const RasterCamera cam = TestCamera(90, 70);
  for (int C : {1, 3, 7}) {
    SCOPED_TRACE(C);
    const GaussianSet g = DenseScene(cam, 800, C, 50 + C);
    RasterOptions opt;
    opt.channel_grads_only = true;
    RasterContext<float> ctx;
    RasterOutput<float> out;
    RasterGradients<float> grads;
    const std::vector<float> dimage = RandomGrad(static_cast<size_t>(C) * cam.width * cam.height, 8);
    RasterizeForward(ExtraInputs(g), cam, opt, &ctx, &out);
    RasterizeBackward(ExtraInputs(g), cam, opt, {dimage.data(), nullptr, nullptr}, &ctx, &grads);
    CompositingWeights w;
    CaptureCompositingWeights(ctx, &w);
    WeightsBackwardScratch scratch;
    std::vector<float> dvalues;
    RenderWithWeightsBackward(w, dimage.data(), C, &dvalues, &scratch);
    const float scale = MaxAbsF(grads.features);
    ASSERT_GT(scale, 0.0f);
    EXPECT_LT(MaxDiff(dvalues, grads.features), 2e-5f * scale);
    // Reused scratch: a second call gives the same result.
    std::vector<float> again;
    RenderWithWeightsBackward(w, dimage.data(), C, &again, &scratch);
    EXPECT_EQ(again, dvalues);
  }
}

TEST(FrozenGeometry, EmptySceneAndBadChannelCounts) {
  const RasterCamera cam = TestCamera(20, 20);
  GaussianSet g;
  g.num_extra = 1;
  g.Resize(0);
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(ExtraInputs(g), cam, {}, &ctx, &out);
  CompositingWeights w;
  CaptureCompositingWeights(ctx, &w);
  EXPECT_EQ(w.num_entries(), 0u);
  std::vector<float> image;
  RenderWithWeights(w, nullptr, 1, &image);
  EXPECT_EQ(image, std::vector<float>(400, 0.0f));
  EXPECT_THROW(RenderWithWeights(w, nullptr, 0, &image), carf::InputError);
  EXPECT_THROW(RenderWithWeights(w, nullptr, kMaxChannels + 1, &image), carf::InputError);
  RasterContext<float> fresh;
  EXPECT_THROW(CaptureCompositingWeights(fresh, &w), carf::InternalError);
}

}  // namespace
}  // namespace carf::splat
