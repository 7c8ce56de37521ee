// One pretraining iteration with every per-step array on the GPU (docs/cuda.md):
// parameters, Adam moments and densification statistics live in device
// buffers between steps; a step renders with the device-resident rasterizer
// (device_raster.h), evaluates the loss and its gradient (cuda/device_loss.cu),
// runs the backward, tests the gradients for NaN/inf, steps Adam and gathers
// the statistics (cuda/device_optim.cu) without leaving the device. The rare
// steps that change the set's shape (densification, opacity reset, the SH
// degree raise) bring the arrays to the host, run the CPU code of densify.h
// on them and upload the result: one code path for what the checkpoint
// format and the CPU trainer define, so checkpoints stay interchangeable.
// The order of a step is trainer.cc's TrainStep.
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>

#include "carf/core/cuda_memory.h"
#include "carf/core/error.h"
#include "carf/fitting/device_adam.h"
#include "carf/gs_train/image_loss.h"
#include "carf/splat/device_raster.h"
#include "cuda/device_kernels.h"
#include "cuda/device_trainer.h"

namespace carf::gs_train::detail {

using carf::cuda::DeviceBuffer;

// TrainScratch::device: the state's arrays on the GPU.
struct DeviceTrainer {
  const TrainerState* owner = nullptr;  // the state these arrays mirror
  int64_t step = -1;
  size_t n = 0;
  int sh_degree = -1;
  bool host_stale = false;  // the device holds newer arrays than the host state
  DeviceBuffer<float> means, log_scales, rotations, logit_opacities, sh;
  DeviceBuffer<float> m[kNumParamGroups], v[kNumParamGroups];
  DeviceBuffer<float> grad_accum, max_radii;
  DeviceBuffer<int32_t> denom;
  DeviceBuffer<float> target, image_grad;
  cuda::LossScratch* loss = cuda::NewLossScratch();
  splat::RasterContext<float> context;

  DeviceTrainer() = default;
  DeviceTrainer(const DeviceTrainer&) = delete;
  DeviceTrainer& operator=(const DeviceTrainer&) = delete;
  ~DeviceTrainer() { cuda::DeleteLossScratch(loss); }

  DeviceBuffer<float>* Params(ParamGroup group) {
    switch (group) {
      case ParamGroup::kMeans: return &means;
      case ParamGroup::kLogScales: return &log_scales;
      case ParamGroup::kRotations: return &rotations;
      case ParamGroup::kLogitOpacities: return &logit_opacities;
      default: return &sh;
    }
  }
};

namespace {

std::vector<float>* HostParams(ParamGroup group, splat::GaussianSet* g) {
  switch (group) {
    case ParamGroup::kMeans: return &g->means;
    case ParamGroup::kLogScales: return &g->log_scales;
    case ParamGroup::kRotations: return &g->rotations;
    case ParamGroup::kLogitOpacities: return &g->logit_opacities;
    default: return &g->sh;
  }
}

DeviceTrainer& TrainerOf(TrainScratch* scratch) {
  if (!scratch->device) scratch->device = std::make_shared<DeviceTrainer>();
  return *scratch->device;
}

bool Attached(const DeviceTrainer& d, const TrainerState& state) {
  return d.owner == &state && d.step == state.step && d.n == state.gaussians.size() &&
         d.sh_degree == state.gaussians.sh_degree;
}

void Upload(TrainerState& state, DeviceTrainer& d) {
  splat::GaussianSet& g = state.gaussians;
  for (int k = 0; k < kNumParamGroups; ++k) {
    const auto group = static_cast<ParamGroup>(k);
    const std::vector<float>& p = *HostParams(group, &g);
    d.Params(group)->Upload(p.data(), p.size());
    d.m[k].Upload(state.adam.groups[k].m.data(), state.adam.groups[k].m.size());
    d.v[k].Upload(state.adam.groups[k].v.data(), state.adam.groups[k].v.size());
  }
  d.grad_accum.Upload(state.stats.grad_accum.data(), state.stats.grad_accum.size());
  d.denom.Upload(state.stats.denom.data(), state.stats.denom.size());
  d.max_radii.Upload(state.stats.max_radii.data(), state.stats.max_radii.size());
  d.owner = &state;
  d.step = state.step;
  d.n = g.size();
  d.sh_degree = g.sh_degree;
  d.host_stale = false;
}

void Download(DeviceTrainer& d, TrainerState* state) {
  if (!d.host_stale || d.owner != state) return;
  splat::GaussianSet& g = state->gaussians;
  for (int k = 0; k < kNumParamGroups; ++k) {
    const auto group = static_cast<ParamGroup>(k);
    std::vector<float>& p = *HostParams(group, &g);
    d.Params(group)->Download(p.data(), p.size());
    d.m[k].Download(state->adam.groups[k].m.data(), state->adam.groups[k].m.size());
    d.v[k].Download(state->adam.groups[k].v.data(), state->adam.groups[k].v.size());
  }
  d.grad_accum.Download(state->stats.grad_accum.data(), state->stats.grad_accum.size());
  d.denom.Download(state->stats.denom.data(), state->stats.denom.size());
  d.max_radii.Download(state->stats.max_radii.data(), state->stats.max_radii.size());
  d.host_stale = false;
}

}  // namespace

void SyncFromDevice(TrainScratch* scratch, TrainerState* state) {
  if (!scratch->device) return;
  Download(*scratch->device, state);
}

StepReport TrainStepCuda(const TrainOptions& o, double extent, const splat::RasterCamera& camera,
                         const fitting::ViewImage& target, TrainerState* state, TrainScratch* scratch) {
  splat::GaussianSet& g = state->gaussians;
  CARF_ASSERT(target.width == camera.width && target.height == camera.height);
  CARF_ASSERT(g.size() > 0);
  DeviceTrainer& d = TrainerOf(scratch);
  if (!Attached(d, *state)) Upload(*state, d);
  const int64_t s = state->step + 1;
  // The set's shape changes on the host (densify.h), between a download and an upload.
  auto on_host = [&](const auto& change) {
    Download(d, state);
    change();
    Upload(*state, d);
  };
  if (s % o.sh_degree_interval == 0 && g.sh_degree < o.max_sh_degree)
    on_host([&] { RaiseShDegree(&g, &state->adam); });

  splat::RasterOptions& raster = scratch->raster;
  raster.background = o.background;
  raster.render_depth = false;
  splat::RasterInputs<float> in;
  in.num_gaussians = g.size();
  in.means = d.means.data();
  in.log_scales = d.log_scales.data();
  in.rotations = d.rotations.data();
  in.logit_opacities = d.logit_opacities.data();
  in.sh = d.sh.data();
  in.sh_degree = g.sh_degree;
  const size_t pixels = static_cast<size_t>(camera.width) * camera.height;
  d.target.Upload(target.rgb.data(), 3 * pixels);
  splat::DeviceRasterOutput out;
  splat::RasterizeForwardOnDevice(in, camera, raster, &d.context, &out);
  float* image_grad = d.image_grad.Reserve(3 * pixels);
  const cuda::DeviceLossSums sums =
      cuda::DevicePhotometricLoss(3, camera.height, camera.width, out.image, d.target.data(), o.ssim_lambda,
                                  image_grad, d.loss);
  StepReport report;
  report.step = s;
  const double count = 3.0 * static_cast<double>(pixels);
  report.ssim = sums.ssim;
  report.l1 = sums.abs_sum / count;
  report.loss = (1.0 - o.ssim_lambda) * report.l1 + o.ssim_lambda * (1.0 - report.ssim);
  const double mse = sums.sq_sum / count;
  report.psnr = mse > 0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
  if (!std::isfinite(report.loss)) ThrowError("training diverged: non-finite loss at step {}", s);
  splat::RasterOutputGrads<float> og;
  og.image = image_grad;
  splat::DeviceRasterGradients gr;
  splat::RasterizeBackwardOnDevice(in, camera, raster, og, &d.context, &gr);
  const size_t n = g.size();
  const cuda::DeviceSpan checks[] = {{gr.means, n * 3}, {gr.log_scales, n * 3}, {gr.rotations, n * 4},
                                     {gr.logit_opacities, n}, {gr.channels, g.sh.size()}};
  if (!cuda::DeviceAllFinite(checks, std::size(checks)))
    ThrowError("training diverged: non-finite gradient at step {}", s);

  // Optimiser step, one group at a time (trainer.cc's rates).
  d.host_stale = true;
  const fitting::AdamOptions& adam = o.adam;
  auto group = [&](ParamGroup pg) { return static_cast<int>(pg); };
  const double position_lr = o.lr.Position(s, extent);
  fitting::DeviceAdamStep(adam, position_lr, position_lr, 0, gr.means, n * 3, d.means.data(), d.m[group(ParamGroup::kMeans)].data(),
           d.v[group(ParamGroup::kMeans)].data(), &state->adam[ParamGroup::kMeans]);
  fitting::DeviceAdamStep(adam, o.lr.scale, o.lr.scale, 0, gr.log_scales, n * 3, d.log_scales.data(),
           d.m[group(ParamGroup::kLogScales)].data(), d.v[group(ParamGroup::kLogScales)].data(),
           &state->adam[ParamGroup::kLogScales]);
  fitting::DeviceAdamStep(adam, o.lr.rotation, o.lr.rotation, 0, gr.rotations, n * 4, d.rotations.data(),
           d.m[group(ParamGroup::kRotations)].data(), d.v[group(ParamGroup::kRotations)].data(),
           &state->adam[ParamGroup::kRotations]);
  fitting::DeviceAdamStep(adam, o.lr.opacity, o.lr.opacity, 0, gr.logit_opacities, n, d.logit_opacities.data(),
           d.m[group(ParamGroup::kLogitOpacities)].data(), d.v[group(ParamGroup::kLogitOpacities)].data(),
           &state->adam[ParamGroup::kLogitOpacities]);
  fitting::DeviceAdamStep(adam, o.lr.sh_dc, o.lr.sh_dc / o.lr.sh_rest_divisor, g.num_sh_coeffs() * 3, gr.channels, g.sh.size(),
           d.sh.data(), d.m[group(ParamGroup::kSh)].data(), d.v[group(ParamGroup::kSh)].data(),
           &state->adam[ParamGroup::kSh]);

  // Adaptive density control.
  if (s < o.densify_until) {
    cuda::DeviceAccumulateStats(n, gr.means2d, out.radii, camera.width, camera.height, d.grad_accum.data(),
                                d.denom.data(), d.max_radii.data());
    if (s > o.densify_from && s % o.densify_interval == 0) {
      const bool prune_big = s > o.opacity_reset_interval;
      on_host([&] {
        report.densify = DensifyAndPrune(o.densify, extent, prune_big, &state->rng, &g, &state->adam, &state->stats);
      });
      report.densified = true;
    }
    if (o.opacity_reset_interval > 0 && s % o.opacity_reset_interval == 0 && s + o.opacity_reset_interval <= o.steps) {
      on_host([&] { ResetOpacities(o.opacity_reset_value, &g, &state->adam); });
      report.opacity_reset = true;
    }
  }
  state->step = s;
  d.step = s;
  report.num_gaussians = g.size();
  return report;
}

}  // namespace carf::gs_train::detail
