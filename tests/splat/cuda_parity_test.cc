// The CUDA backend against the CPU backend (the reference): forward outputs
// within 1e-4, gradients within 1e-3 relative error, on random scenes (every
// SH degree, 1..32 feature channels, depth and alpha losses, the channel-only
// backward) and on edge cases (empty scenes, odd image sizes, saturated
// pixels). Skipped with one line when no CUDA device is usable (or the build
// has no backend); the build still compiles it, so CI checks that it builds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "carf/core/device.h"
#include "carf/core/error.h"
#include "carf/splat/device_raster.h"
#include "carf/splat/device_weights.h"
#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"
#include "gpu_test_support.h"
#include "test_scenes.h"

namespace carf::splat {
namespace {

using testing::RandomScene;
using testing::SceneOptions;
using testing::TestCamera;

using carf::testing::MaxAbs;
using carf::testing::MaxAbsDiff;
using carf::testing::RelativeError;
#if defined(CARF_WITH_CUDA)
using carf::testing::DeviceArray;
using carf::testing::ToHost;
#endif

std::vector<float> RandomGrad(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> g(n);
  for (float& x : g) x = u(rng);
  return g;
}

struct RunResult {
  RasterOutput<float> out;
  RasterGradients<float> grads;
};

RunResult Render(const RasterInputs<float>& in, const RasterCamera& cam, RasterOptions opt, RasterDevice device,
           const std::vector<float>& dimage, const std::vector<float>* ddepth, const std::vector<float>* dalpha) {
  opt.device = device;
  RasterContext<float> ctx;
  RunResult r;
  RasterizeForward(in, cam, opt, &ctx, &r.out);
  RasterOutputGrads<float> og;
  og.image = dimage.data();
  og.depth = ddepth ? ddepth->data() : nullptr;
  og.alpha = dalpha ? dalpha->data() : nullptr;
  RasterizeBackward(in, cam, opt, og, &ctx, &r.grads);
  return r;
}

void ExpectParity(const RasterInputs<float>& in, const RasterCamera& cam, const RasterOptions& opt,
                  bool depth_alpha_losses, const std::string& label) {
  const size_t plane = static_cast<size_t>(cam.width) * cam.height;
  const std::vector<float> dimage = RandomGrad(plane * in.channels(), 11);
  const std::vector<float> ddepth = RandomGrad(plane, 12), dalpha = RandomGrad(plane, 13);
  const std::vector<float>* dd = depth_alpha_losses ? &ddepth : nullptr;
  const std::vector<float>* da = depth_alpha_losses ? &dalpha : nullptr;
  const RunResult cpu = Render(in, cam, opt, RasterDevice::kCpu, dimage, dd, da);
  const RunResult gpu = Render(in, cam, opt, RasterDevice::kCuda, dimage, dd, da);
  EXPECT_LT(MaxAbsDiff(gpu.out.image, cpu.out.image), 1e-4) << label;
  EXPECT_LT(MaxAbsDiff(gpu.out.alpha, cpu.out.alpha), 1e-4) << label;
  if (opt.render_depth) {
    // Depth is z-weighted (z up to 6): the same relative bound.
    EXPECT_LT(MaxAbsDiff(gpu.out.depth, cpu.out.depth), 1e-4 * std::max(1.0, MaxAbs(cpu.out.depth))) << label;
  } else {
    EXPECT_TRUE(gpu.out.depth.empty()) << label;
  }
  EXPECT_EQ(gpu.out.radii, cpu.out.radii) << label;
  const auto& g = gpu.grads;
  const auto& c = cpu.grads;
  EXPECT_LT(RelativeError(in.sh ? g.sh : g.features, in.sh ? c.sh : c.features), 1e-3) << label << ": channels";
  if (opt.channel_grads_only) {
    EXPECT_TRUE(g.means.empty() && g.log_scales.empty() && g.rotations.empty()) << label;
    return;
  }
  EXPECT_LT(RelativeError(g.means, c.means), 1e-3) << label << ": means";
  EXPECT_LT(RelativeError(g.means2d, c.means2d), 1e-3) << label << ": means2d";
  EXPECT_LT(RelativeError(g.log_scales, c.log_scales), 1e-3) << label << ": log_scales";
  EXPECT_LT(RelativeError(g.rotations, c.rotations), 1e-3) << label << ": rotations";
  EXPECT_LT(RelativeError(g.logit_opacities, c.logit_opacities), 1e-3) << label << ": opacities";
}

TEST(CudaParity, ShScenesEveryDegree) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(97, 75);  // not a multiple of the tile size
  for (int degree = 0; degree <= 3; ++degree) {
    SceneOptions o;
    o.num = 400;
    o.sh_degree = degree;
    const GaussianSet g = RandomScene(cam, o, 100 + degree);
    RasterOptions opt;
    opt.background = {0.2, 0.5, 0.9};
    ExpectParity(ShInputs(g), cam, opt, true, "SH degree " + std::to_string(degree));
  }
}

TEST(CudaParity, FeatureChannelsAndLossKinds) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(64, 48);
  for (int C : {1, 2, 3, 7, 16, 32}) {
    SceneOptions o;
    o.num = 300;
    o.num_extra = C;
    const GaussianSet g = RandomScene(cam, o, 200 + C);
    RasterOptions opt;
    ExpectParity(ExtraInputs(g), cam, opt, false, "C = " + std::to_string(C) + ", image loss");
    ExpectParity(ExtraInputs(g), cam, opt, true, "C = " + std::to_string(C) + ", depth and alpha losses");
    opt.render_depth = false;
    ExpectParity(ExtraInputs(g), cam, opt, true, "C = " + std::to_string(C) + ", no depth output");
  }
}

TEST(CudaParity, ChannelOnlyBackward) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(80, 60);
  SceneOptions o;
  o.num = 500;
  o.num_extra = 1;
  const GaussianSet g = RandomScene(cam, o, 7);
  RasterOptions opt;
  opt.channel_grads_only = true;
  ExpectParity(ExtraInputs(g), cam, opt, false, "logit channel");
  ExpectParity(ShInputs(g), cam, opt, false, "SH channels");
}

TEST(CudaParity, SaturatedPixelsAndEmptyScenes) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(48, 40);
  // Many large, nearly opaque Gaussians: every pixel reaches the T < 1e-4 stop.
  SceneOptions o;
  o.num = 200;
  o.min_log_scale = -1.5;
  o.max_log_scale = -0.5;
  o.min_opacity = 0.9;
  o.max_opacity = 0.99;
  const GaussianSet g = RandomScene(cam, o, 3);
  ExpectParity(ShInputs(g), cam, {}, true, "saturated");
  o.num = 0;
  const GaussianSet empty = RandomScene(cam, o, 4);
  ExpectParity(ShInputs(empty), cam, {}, true, "empty");
}

TEST(CudaParity, ContextsAreReusedAcrossSizes) {
  CARF_REQUIRE_CUDA();
  // One context through several image sizes and scene sizes (buffers grow and
  // are reused): every render equals a fresh CPU render.
  RasterContext<float> ctx;
  RasterOptions opt;
  opt.device = RasterDevice::kCuda;
  for (int k = 0; k < 4; ++k) {
    const RasterCamera cam = TestCamera(40 + 23 * k, 30 + 17 * (3 - k));
    SceneOptions o;
    o.num = 100 + 150 * ((k * 7) % 4);
    const GaussianSet g = RandomScene(cam, o, 50 + k);
    RasterOutput<float> gpu, cpu;
    RasterizeForward(ShInputs(g), cam, opt, &ctx, &gpu);
    RasterContext<float> cpu_ctx;
    RasterizeForward(ShInputs(g), cam, {}, &cpu_ctx, &cpu);
    EXPECT_LT(MaxAbsDiff(gpu.image, cpu.image), 1e-4) << "render " << k;
  }
}

TEST(CudaParity, MisuseIsRefused) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(32, 32);
  SceneOptions o;
  o.num = 20;
  const GaussianSet g = RandomScene(cam, o, 1);
  RasterOptions cuda;
  cuda.device = RasterDevice::kCuda;
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterizeForward(ShInputs(g), cam, cuda, &ctx, &out);
  // Weights are captured from CPU passes only.
  CompositingWeights w;
  EXPECT_THROW(CaptureCompositingWeights(ctx, &w), InputError);
  // A backward on the other device than its forward.
  const std::vector<float> dimage(3 * 32 * 32, 1.0f);
  RasterOutputGrads<float> og;
  og.image = dimage.data();
  RasterGradients<float> grads;
  EXPECT_THROW(RasterizeBackward(ShInputs(g), cam, {}, og, &ctx, &grads), InternalError);
  // Double precision stays on the CPU.
  RasterInputs<double> in;
  in.num_gaussians = 0;
  std::vector<double> sh(3, 0.0);
  in.sh = sh.data();
  RasterContext<double> dctx;
  RasterOutput<double> dout;
  EXPECT_THROW(RasterizeForward(in, cam, cuda, &dctx, &dout), InputError);
}

#if defined(CARF_WITH_CUDA)
TEST(CudaParity, DeviceResidentCallsEqualTheHostApi) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(70, 50);
  SceneOptions o;
  o.num = 300;
  const GaussianSet g = RandomScene(cam, o, 21);
  const size_t plane = 70 * 50;
  const std::vector<float> dimage = RandomGrad(plane * 3, 31), ddepth = RandomGrad(plane, 32);
  RasterOptions opt;
  opt.device = RasterDevice::kCuda;
  opt.background = {0.1, 0.2, 0.3};
  const RunResult host = Render(ShInputs(g), cam, opt, RasterDevice::kCuda, dimage, &ddepth, nullptr);

  DeviceArray means(g.means), scales(g.log_scales), rots(g.rotations), ops(g.logit_opacities), sh(g.sh);
  DeviceArray d_image(dimage), d_depth(ddepth);
  RasterInputs<float> in = ShInputs(g);
  in.means = means.ptr;
  in.log_scales = scales.ptr;
  in.rotations = rots.ptr;
  in.logit_opacities = ops.ptr;
  in.sh = sh.ptr;
  RasterContext<float> ctx;
  DeviceRasterOutput out;
  RasterizeForwardOnDevice(in, cam, opt, &ctx, &out);
  // The same kernels on the same values: equal bit for bit.
  EXPECT_EQ(ToHost(out.image, plane * 3), host.out.image);
  EXPECT_EQ(ToHost(out.alpha, plane), host.out.alpha);
  EXPECT_GT(DeviceRasterBytes(ctx), 0u);
  RasterOutputGrads<float> og;
  og.image = d_image.ptr;
  og.depth = d_depth.ptr;
  DeviceRasterGradients grads;
  RasterizeBackwardOnDevice(in, cam, opt, og, &ctx, &grads);
  const size_t n = g.size();
  // Atomics sum in any order: equal to float rounding, not bit for bit.
  EXPECT_LT(RelativeError(ToHost(grads.means, n * 3), host.grads.means), 1e-5);
  EXPECT_LT(RelativeError(ToHost(grads.channels, g.sh.size()), host.grads.sh), 1e-5);
  EXPECT_LT(RelativeError(ToHost(grads.logit_opacities, n), host.grads.logit_opacities), 1e-5);
}

TEST(CudaParity, CapturedWeightsOnTheDeviceMatchTheCpu) {
  CARF_REQUIRE_CUDA();
  const RasterCamera cam = TestCamera(83, 61);
  SceneOptions o;
  o.num = 400;
  o.num_extra = 4;
  const GaussianSet g = RandomScene(cam, o, 77);
  const RasterInputs<float> in = ExtraInputs(g);
  RasterOptions cpu_opt, gpu_opt;
  gpu_opt.device = RasterDevice::kCuda;
  RasterContext<float> cpu_ctx, gpu_ctx;
  RasterOutput<float> cpu_out, gpu_out;
  RasterizeForward(in, cam, cpu_opt, &cpu_ctx, &cpu_out);
  RasterizeForward(in, cam, gpu_opt, &gpu_ctx, &gpu_out);
  CompositingWeights cpu_w;
  CaptureCompositingWeights(cpu_ctx, &cpu_w);
  DeviceCompositingWeights gpu_w;
  CaptureCompositingWeightsOnDevice(gpu_ctx, &gpu_w);
  EXPECT_GT(gpu_w.bytes(), 0u);
  // The same pairs (up to a rare 1/255 or 1e-4 threshold decided the other
  // way by float rounding) and weights.
  const CompositingWeights host = gpu_w.ToHost();
  ASSERT_EQ(host.offsets.size(), cpu_w.offsets.size());
  EXPECT_NEAR(static_cast<double>(host.num_entries()), static_cast<double>(cpu_w.num_entries()),
              1e-3 * cpu_w.num_entries());
  // Products: the device's sparse render against the CPU's, and its backward.
  const size_t plane = 83 * 61;
  DeviceArray values(g.extra), image(std::vector<float>(plane * 4, 0.0f));
  RenderWithWeightsOnDevice(gpu_w, values.ptr, 4, image.ptr);
  std::vector<float> cpu_image;
  RenderWithWeights(cpu_w, g.extra.data(), 4, &cpu_image);
  EXPECT_LT(MaxAbsDiff(ToHost(image.ptr, plane * 4), cpu_image), 1e-4);
  EXPECT_LT(MaxAbsDiff(ToHost(image.ptr, plane * 4), gpu_out.image), 1e-5);  // the forward's own image
  const std::vector<float> dimage = RandomGrad(plane * 4, 41);
  DeviceArray d_image(dimage), dvalues(std::vector<float>(g.extra.size(), 0.0f));
  RenderWithWeightsBackwardOnDevice(gpu_w, d_image.ptr, 4, dvalues.ptr);
  std::vector<float> cpu_dvalues;
  WeightsBackwardScratch scratch;
  RenderWithWeightsBackward(cpu_w, dimage.data(), 4, &cpu_dvalues, &scratch);
  EXPECT_LT(RelativeError(ToHost(dvalues.ptr, g.extra.size()), cpu_dvalues), 1e-3);
  // Twice the same backward: the gather is deterministic.
  RenderWithWeightsBackwardOnDevice(gpu_w, d_image.ptr, 4, dvalues.ptr);
  const std::vector<float> first = ToHost(dvalues.ptr, g.extra.size());
  RenderWithWeightsBackwardOnDevice(gpu_w, d_image.ptr, 4, dvalues.ptr);
  EXPECT_EQ(ToHost(dvalues.ptr, g.extra.size()), first);
  // A CPU pass cannot be captured on the device.
  DeviceCompositingWeights other;
  EXPECT_THROW(CaptureCompositingWeightsOnDevice(cpu_ctx, &other), InputError);
}
#endif

}  // namespace
}  // namespace carf::splat
