// Pretraining on the GPU against the CPU (the reference): the device loss and
// its gradient, Adam, and whole training runs, including a run that moves
// between the devices mid-way (the checkpoint state is the same on both).
// Skipped with one line without a CUDA device or backend; always compiled.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#if defined(CARF_WITH_CUDA)
#include "cuda/device_kernels.h"
#endif

#include "carf/core/device.h"
#include "carf/core/error.h"
#include "carf/fitting/adam.h"
#include "carf/fitting/device_adam.h"
#include "carf/gs_train/image_loss.h"
#include "carf/gs_train/trainer.h"
#include "carf/splat/device_raster.h"
#include "gpu_test_support.h"
#include "training_fixture.h"

namespace carf::gs_train {
namespace {

using testing::InitFromModel;
using testing::MakeSyntheticScene;
using testing::ShortSchedule;
using testing::SyntheticScene;

using carf::testing::RelativeError;
#if defined(CARF_WITH_CUDA)
using carf::testing::DeviceArray;
#endif

std::vector<float> RandomValues(size_t n, unsigned seed, float lo, float hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

#if defined(CARF_WITH_CUDA)
TEST(CudaPretrain, PhotometricLossAndGradientMatchTheCpu) {
  CARF_REQUIRE_CUDA();
  // Sizes with interior pixels, with every pixel near a border, and odd ones.
  for (const auto& [h, w] : std::vector<std::pair<int, int>>{{48, 64}, {7, 9}, {37, 29}, {120, 13}}) {
    const PlanarImageShape shape{3, h, w};
    const std::vector<float> a = RandomValues(shape.size(), 1 + h, 0.0f, 1.0f);
    const std::vector<float> b = RandomValues(shape.size(), 2 + w, 0.0f, 1.0f);
    std::vector<float> cpu_grad;
    const PhotometricLoss cpu = PhotometricLossAndGradient(shape, a.data(), b.data(), 0.2, &cpu_grad);
    DeviceArray da(a), db(b), dg(std::vector<float>(shape.size(), 0.0f));
    cuda::LossScratch* scratch = cuda::NewLossScratch();
    const cuda::DeviceLossSums gpu = cuda::DevicePhotometricLoss(3, h, w, da.ptr, db.ptr, 0.2, dg.ptr, scratch);
    cuda::DeleteLossScratch(scratch);
    const std::string label = std::to_string(w) + "x" + std::to_string(h);
    EXPECT_NEAR(gpu.ssim, cpu.ssim, 1e-5) << label;
    EXPECT_NEAR(gpu.abs_sum / shape.size(), cpu.l1, 1e-6) << label;
    EXPECT_NEAR(10 * std::log10(shape.size() / gpu.sq_sum), cpu.psnr, 1e-4) << label;
    EXPECT_LT(RelativeError(dg.ToHost(), cpu_grad), 1e-4) << label;
  }
}

TEST(CudaPretrain, AdamMatchesTheCpu) {
  CARF_REQUIRE_CUDA();
  const size_t n = 48 * 1000;  // an SH group: K = 16, 48 values per Gaussian
  const std::vector<float> grads = RandomValues(n, 5, -1.0f, 1.0f);
  std::vector<float> params = RandomValues(n, 6, -2.0f, 2.0f);
  fitting::AdamMoments moments;
  moments.m = RandomValues(n, 7, -0.1f, 0.1f);
  moments.v = RandomValues(n, 8, 0.0f, 0.01f);
  moments.step = 11;
  DeviceArray g(grads), p(params), m(moments.m), v(moments.v);
  std::vector<double> lrs(48, 0.0025 / 20);
  for (int c = 0; c < 3; ++c) lrs[c] = 0.0025;
  fitting::AdamOptions o;
  fitting::AdamUpdate(o, 0.0, grads.data(), n, params.data(), &moments, lrs.data(), lrs.size());
  fitting::AdamMoments device_moments;
  device_moments.step = 11;
  fitting::DeviceAdamStep(o, 0.0025, 0.0025 / 20, 48, g.ptr, n, p.ptr, m.ptr, v.ptr, &device_moments);
  EXPECT_EQ(device_moments.step, moments.step);
  EXPECT_LT(RelativeError(p.ToHost(), params), 1e-6);
  EXPECT_LT(RelativeError(m.ToHost(), moments.m), 1e-6);
  EXPECT_LT(RelativeError(v.ToHost(), moments.v), 1e-6);
}
#endif

// Steps of the same schedule (densification, an opacity reset and SH raises
// included) on one device, then optionally continued on the other.
void TrainOn(splat::RasterDevice device, const TrainOptions& o, const SyntheticScene& s, int64_t until,
             TrainerState* state) {
  TrainScratch scratch;
  scratch.raster.device = device;
  while (state->step < until) {
    const size_t v = 1 + NextTrainView(s.cameras.size() - 1, state);
    TrainStep(o, 3.85, s.cameras[v], s.images[v], state, &scratch);
  }
  SyncTrainerState(&scratch, state);
}

void ExpectClose(const TrainerState& gpu, const TrainerState& cpu, double tolerance, const std::string& label) {
  ASSERT_EQ(gpu.gaussians.size(), cpu.gaussians.size()) << label;
  EXPECT_EQ(gpu.step, cpu.step) << label;
  EXPECT_EQ(gpu.gaussians.sh_degree, cpu.gaussians.sh_degree) << label;
  EXPECT_LT(RelativeError(gpu.gaussians.means, cpu.gaussians.means), tolerance) << label << ": means";
  EXPECT_LT(RelativeError(gpu.gaussians.log_scales, cpu.gaussians.log_scales), tolerance) << label << ": scales";
  EXPECT_LT(RelativeError(gpu.gaussians.logit_opacities, cpu.gaussians.logit_opacities), tolerance)
      << label << ": opacities";
  EXPECT_LT(RelativeError(gpu.gaussians.sh, cpu.gaussians.sh), tolerance) << label << ": sh";
  for (int k = 0; k < kNumParamGroups; ++k) EXPECT_EQ(gpu.adam.groups[k].step, cpu.adam.groups[k].step) << label;
  EXPECT_EQ(gpu.view_order, cpu.view_order) << label;
}

TEST(CudaPretrain, TrainingRunsAgreeAndMoveBetweenDevices) {
  CARF_REQUIRE_CUDA();
  const SyntheticScene s = MakeSyntheticScene();
  const TrainOptions o = ShortSchedule(40);
  TrainerState cpu, gpu, mixed;
  cpu.Initialise(InitFromModel(s), 0);
  gpu.Initialise(InitFromModel(s), 0);
  mixed.Initialise(InitFromModel(s), 0);
  // Before the first densification: float rounding only.
  TrainOn(splat::RasterDevice::kCpu, o, s, 9, &cpu);
  TrainOn(splat::RasterDevice::kCuda, o, s, 9, &gpu);
  ExpectClose(gpu, cpu, 1e-3, "9 steps");
  // Through densification, an opacity reset and SH raises.
  TrainOn(splat::RasterDevice::kCpu, o, s, 40, &cpu);
  TrainOn(splat::RasterDevice::kCuda, o, s, 40, &gpu);
  ExpectClose(gpu, cpu, 2e-2, "40 steps");
  // CPU -> GPU -> CPU.
  TrainOn(splat::RasterDevice::kCpu, o, s, 15, &mixed);
  TrainOn(splat::RasterDevice::kCuda, o, s, 30, &mixed);
  TrainOn(splat::RasterDevice::kCpu, o, s, 40, &mixed);
  ExpectClose(mixed, cpu, 2e-2, "CPU, GPU, CPU");
  // The held-out view renders alike from both models.
  const splat::RasterOptions raster;
  const double p_cpu = EvaluateView(cpu.gaussians, s.cameras[0], s.images[0], raster).psnr;
  const double p_gpu = EvaluateView(gpu.gaussians, s.cameras[0], s.images[0], raster).psnr;
  EXPECT_NEAR(p_gpu, p_cpu, 0.1);
}

TEST(CudaPretrain, WithoutADeviceTheStepIsRefused) {
  if (splat::DeviceRasterAvailable()) GTEST_SKIP() << "a CUDA device exists: nothing to refuse";
  const SyntheticScene s = MakeSyntheticScene(4, 20, 24, 18);
  TrainerState state;
  state.Initialise(InitFromModel(s), 0);
  TrainScratch scratch;
  scratch.raster.device = splat::RasterDevice::kCuda;
  EXPECT_THROW(TrainStep(ShortSchedule(5), 1.0, s.cameras[1], s.images[1], &state, &scratch), InputError);
  EXPECT_EQ(state.step, 0);
}

}  // namespace
}  // namespace carf::gs_train
