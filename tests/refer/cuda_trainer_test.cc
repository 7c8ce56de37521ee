// The field's training on the GPU against the CPU: the device renderers
// against ViewRenderer (captured weights and re-rasterised views), and
// DeviceTrainer against Trainer step by step (the same draws, losses and
// gradient norms), with checkpoint states passed between the two. Skips
// without a device (label gpu; scripts/cuda_emulation.sh runs it on the CPU).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "gpu_test_support.h"
#include "refer_test_util.h"
#include "splat/test_scenes.h"
#include "carf/refer/trainer.h"
#include "carf/refer/view_renderer.h"

#if defined(CARF_WITH_CUDA)
#include "carf/refer/device_trainer.h"
#include "carf/refer/device_view_renderer.h"
#endif

namespace carf::refer {
namespace {

// Four small views of one random scene, three queries of two objects with
// random word states and masks, every view paired with every other.
struct Scene {
  splat::GaussianSet gaussians;
  std::vector<splat::RasterCamera> cameras;
  TrainingSet set;
  FieldLayout layout;
};

Scene MakeScene(int num_views = 4) {
  Scene s;
  const splat::RasterCamera base = splat::testing::TestCamera(40, 32);
  splat::testing::SceneOptions so;
  so.num = 300;
  s.gaussians = splat::testing::RandomScene(base, so, 11);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int v = 0; v < num_views; ++v) {
    splat::RasterCamera c = base;
    c.cam_from_world_translation[0] += 0.04 * v;
    s.cameras.push_back(c);
    TrainView tv;
    tv.width = c.width;
    tv.height = c.height;
    tv.camera = RowVec<float>::Zero(kCameraDescriptorSize);
    for (int k = 0; k < kCameraDescriptorSize; ++k) tv.camera[k] = u(rng);
    s.set.views.push_back(tv);
  }
  const FieldConfig config = testing::TinyConfig(CamFusion::kMlp, Selection::kLerf);
  const size_t n = s.gaussians.size();
  s.set.positions.resize(static_cast<Eigen::Index>(n), 3);
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) s.set.positions(static_cast<Eigen::Index>(i), k) = s.gaussians.means[3 * i + k] / 4.0f;
  }
  s.set.objects = {"a", "b"};
  for (int q = 0; q < 3; ++q) {
    TrainQuery tq;
    tq.id = "q" + std::to_string(q);
    tq.object = q == 2 ? 1 : 0;
    tq.words.resize(2 + q, config.text_hidden);
    for (int r = 0; r < tq.words.rows(); ++r)
      for (int c = 0; c < tq.words.cols(); ++c) tq.words(r, c) = u(rng);
    for (int v = 0; v < num_views; ++v) {
      tq.mask_views.push_back(v);
      std::vector<uint8_t> mask(static_cast<size_t>(base.width * base.height));
      for (uint8_t& m : mask) m = u(rng) > 0.3f ? 255 : static_cast<uint8_t>(60 * (u(rng) + 1));
      tq.masks.push_back(mask);
      for (int w = v + 1; w < num_views; ++w) tq.pairs.emplace_back(v, w);
    }
    s.set.queries.push_back(std::move(tq));
  }
  s.set.canonical.push_back(Mat<float>::Constant(2, config.text_hidden, 0.3f));
  s.set.partners.resize(static_cast<size_t>(num_views));
  for (int v = 0; v < num_views; ++v)
    for (int w = 0; w < num_views; ++w)
      if (v != w) s.set.partners[static_cast<size_t>(v)].push_back(w);
  s.layout = FieldLayout::Build(config, n);
  return s;
}

std::vector<int> AllViews(const Scene& s) {
  std::vector<int> v;
  for (size_t i = 0; i < s.cameras.size(); ++i) v.push_back(static_cast<int>(i));
  return v;
}

#if defined(CARF_WITH_CUDA)
// The device renderer's image and backward for random logits against the CPU's.
void ExpectRendererParity(const Scene& s, size_t budget) {
  ViewRenderer cpu(s.gaussians, s.cameras);
  DeviceViewRenderer gpu(s.gaussians, s.cameras);
  cpu.CaptureWeights(AllViews(s), budget);
  gpu.CaptureWeights(AllViews(s), budget);
  ASSERT_EQ(gpu.num_cached(), cpu.num_cached()) << "budget " << budget;
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(-3, 3);
  std::vector<float> logits(s.gaussians.size());
  for (float& x : logits) x = u(rng);
  carf::testing::DeviceArray dlogits(logits);
  for (int v : AllViews(s)) {
    std::vector<float> image, back;
    cpu.Render(v, logits.data(), &image);
    const std::vector<float> gimage = carf::testing::ToHost(gpu.Render(v, dlogits.ptr), image.size());
    EXPECT_LE(carf::testing::MaxAbsDiff(gimage, image), 1e-4 * carf::testing::MaxAbs(image)) << "view " << v;
    std::vector<float> dimage(image.size());
    for (float& x : dimage) x = u(rng);
    carf::testing::DeviceArray ddimage(dimage);
    cpu.Backward(v, dimage.data(), &back);
    const std::vector<float> gback = carf::testing::ToHost(gpu.Backward(v, ddimage.ptr), back.size());
    EXPECT_LE(carf::testing::RelativeError(gback, back), 1e-4) << "view " << v << " cached " << gpu.cached(v);
  }
}
#endif

TEST(CudaTrainerTest, RenderersMatchTheCpuCapturedAndRasterised) {
  CARF_REQUIRE_CUDA();
#if defined(CARF_WITH_CUDA)
  const Scene s = MakeScene();
  ExpectRendererParity(s, size_t{1} << 30);  // every view captured
  ExpectRendererParity(s, 0);                // every view re-rasterised
#endif
}

TEST(CudaTrainerTest, StepsMatchTheCpuAndStatesPassBetweenThem) {
  CARF_REQUIRE_CUDA();
#if defined(CARF_WITH_CUDA)
  const Scene s = MakeScene();
  TrainOptions o;
  o.steps = 100;
  o.views = 2;
  o.queries_per_step = 2;
  ViewRenderer cpu_renderer(s.gaussians, s.cameras);
  DeviceViewRenderer gpu_renderer(s.gaussians, s.cameras);
  // Half the views captured, the others re-rasterised, on both devices.
  const size_t budget = [&] {
    ViewRenderer probe(s.gaussians, s.cameras);
    probe.CaptureWeights({0, 1}, size_t{1} << 30);
    return probe.cache_bytes();
  }();
  cpu_renderer.CaptureWeights(AllViews(s), budget);
  gpu_renderer.CaptureWeights(AllViews(s), budget + budget / 2);
  ASSERT_GT(gpu_renderer.num_cached(), 0u);
  ASSERT_LT(gpu_renderer.num_cached(), s.cameras.size());
  Trainer cpu(s.layout, o, s.set, cpu_renderer, 2);
  DeviceTrainer gpu(s.layout, o, s.set, gpu_renderer);
  TrainerState cs = InitialTrainerState(s.layout, 5), gs = cs;
  for (int k = 0; k < 4; ++k) {
    const StepReport rc = cpu.Step(&cs);
    const StepReport rg = gpu.Step(&gs);
    EXPECT_EQ(rg.queries, rc.queries) << "step " << rc.step;
    EXPECT_EQ(rg.views, rc.views) << "step " << rc.step;
    EXPECT_NEAR(rg.losses.total, rc.losses.total, 1e-4 * rc.losses.total) << "step " << rc.step;
    EXPECT_NEAR(rg.grad_norm, rc.grad_norm, 1e-3 * rc.grad_norm) << "step " << rc.step;
    EXPECT_EQ(gs.step, cs.step);
  }
  // The device state on the host (what a checkpoint writes), then a CPU
  // step from it: the same loss as the device's next step from its own.
  gpu.Sync(&gs);
  for (size_t g = 0; g < kNumLrGroups; ++g) EXPECT_EQ(gs.adam[g].step, cs.adam[g].step);
  double moved = 0;
  for (size_t i = 0; i < gs.params.size(); ++i) moved = std::max(moved, std::abs(double(gs.params[i]) - cs.params[i]));
  EXPECT_LT(moved, 0.05);  // Adam steps of lr 2.5e-3: rounding moves near-zero gradients by up to a step each
  TrainerState handed = gs;
  Trainer cpu2(s.layout, o, s.set, cpu_renderer, 2);
  const StepReport from_device_state = cpu2.Step(&handed);
  const StepReport on_device = gpu.Step(&gs);
  EXPECT_NEAR(from_device_state.losses.total, on_device.losses.total, 1e-4 * on_device.losses.total);
  // And a CPU state onto a fresh device trainer.
  DeviceTrainer gpu2(s.layout, o, s.set, gpu_renderer);
  TrainerState from_cpu = cs;
  const StepReport a = gpu2.Step(&from_cpu);
  const StepReport b = cpu.Step(&cs);
  EXPECT_NEAR(a.losses.total, b.losses.total, 1e-4 * b.losses.total);
#endif
}

}  // namespace
}  // namespace carf::refer
