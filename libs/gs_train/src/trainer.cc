#include "carf/gs_train/trainer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"
#include "carf/gs_train/image_loss.h"
#include "carf/splat/device_raster.h"
#if defined(CARF_WITH_CUDA)
#include "cuda/device_trainer.h"
#endif

namespace carf::gs_train {

void TrainerState::Initialise(splat::GaussianSet initial, uint64_t seed) {
  step = 0;
  gaussians = std::move(initial);
  InitAdamState(gaussians, &adam);
  stats.Reset(gaussians.size());
  rng.seed(seed);
  view_order.clear();
  view_cursor = 0;
}

// Exponent bits tested without a branch per value, in chunks on the pool (a
// whole model's gradients every step).
bool AllFinite(const std::vector<float>& v) {
  std::atomic<bool> finite{true};
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(v.size()), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    uint32_t bad = 0;
    for (std::ptrdiff_t i = b; i < e; ++i) {
      uint32_t bits;
      std::memcpy(&bits, &v[static_cast<size_t>(i)], sizeof(bits));
      bad |= (bits & 0x7f800000u) == 0x7f800000u ? 1u : 0u;
    }
    if (bad != 0) finite.store(false, std::memory_order_relaxed);
  }, 1 << 16);
  return finite.load();
}

size_t NextTrainView(size_t num_views, TrainerState* state) {
  CARF_ASSERT(num_views > 0);
  if (state->view_order.size() != num_views || state->view_cursor >= state->view_order.size()) {
    state->view_order.resize(num_views);
    std::iota(state->view_order.begin(), state->view_order.end(), 0u);
    for (size_t i = num_views; i > 1; --i) {
      std::swap(state->view_order[i - 1], state->view_order[fitting::UniformIndex(state->rng, i)]);
    }
    state->view_cursor = 0;
  }
  return state->view_order[state->view_cursor++];
}

void SyncTrainerState(TrainScratch* scratch, TrainerState* state) {
#if defined(CARF_WITH_CUDA)
  detail::SyncFromDevice(scratch, state);
#else
  (void)scratch;
  (void)state;
#endif
}

StepReport TrainStep(const TrainOptions& o, double extent, const splat::RasterCamera& camera,
                     const fitting::ViewImage& target, TrainerState* state, TrainScratch* scratch) {
#if defined(CARF_WITH_CUDA)
  if (scratch->raster.device == splat::RasterDevice::kCuda) {
    if (!splat::DeviceRasterAvailable())
      ThrowInput("pretraining: no usable CUDA device on this machine; use --device cpu");
    return detail::TrainStepCuda(o, extent, camera, target, state, scratch);
  }
#endif
  splat::GaussianSet& g = state->gaussians;
  CARF_ASSERT(target.width == camera.width && target.height == camera.height);
  CARF_ASSERT(g.size() > 0);
  const int64_t s = state->step + 1;
  if (s % o.sh_degree_interval == 0 && g.sh_degree < o.max_sh_degree) RaiseShDegree(&g, &state->adam);

  scratch->raster.background = o.background;
  scratch->raster.render_depth = false;  // the loss is on colour only
  const splat::RasterInputs<float> inputs = splat::ShInputs(g);
  splat::RasterizeForward(inputs, camera, scratch->raster, &scratch->context, &scratch->output);
  const PlanarImageShape shape{3, camera.height, camera.width};
  const PhotometricLoss loss = PhotometricLossAndGradient(shape, scratch->output.image.data(), target.rgb.data(),
                                                          o.ssim_lambda, &scratch->image_grad);
  if (!std::isfinite(loss.loss)) ThrowError("training diverged: non-finite loss at step {}", s);
  splat::RasterOutputGrads<float> out_grads;
  out_grads.image = scratch->image_grad.data();
  splat::RasterizeBackward(inputs, camera, scratch->raster, out_grads, &scratch->context, &scratch->grads);
  const splat::RasterGradients<float>& gr = scratch->grads;
  for (const std::vector<float>* v : {&gr.means, &gr.log_scales, &gr.rotations, &gr.logit_opacities, &gr.sh}) {
    if (!AllFinite(*v)) ThrowError("training diverged: non-finite gradient at step {}", s);
  }

  StepReport report;
  report.step = s;
  report.loss = loss.loss;
  report.l1 = loss.l1;
  report.ssim = loss.ssim;
  report.psnr = loss.psnr;

  // Optimiser step, one group at a time.
  const size_t n = g.size();
  const fitting::AdamOptions& adam = o.adam;
  fitting::AdamUpdate(adam, o.lr.Position(s, extent), gr.means.data(), n * 3, g.means.data(), &state->adam[ParamGroup::kMeans]);
  fitting::AdamUpdate(adam, o.lr.scale, gr.log_scales.data(), n * 3, g.log_scales.data(), &state->adam[ParamGroup::kLogScales]);
  fitting::AdamUpdate(adam, o.lr.rotation, gr.rotations.data(), n * 4, g.rotations.data(), &state->adam[ParamGroup::kRotations]);
  fitting::AdamUpdate(adam, o.lr.opacity, gr.logit_opacities.data(), n, g.logit_opacities.data(),
             &state->adam[ParamGroup::kLogitOpacities]);
  const int k = g.num_sh_coeffs();
  std::vector<double> sh_lrs(static_cast<size_t>(k) * 3, o.lr.sh_dc / o.lr.sh_rest_divisor);
  for (int c = 0; c < 3; ++c) sh_lrs[c] = o.lr.sh_dc;
  fitting::AdamUpdate(adam, 0.0, gr.sh.data(), g.sh.size(), g.sh.data(), &state->adam[ParamGroup::kSh], sh_lrs.data(),
             sh_lrs.size());

  // Adaptive density control.
  if (s < o.densify_until) {
    state->stats.Accumulate(gr.means2d, scratch->output.radii, camera.width, camera.height);
    if (s > o.densify_from && s % o.densify_interval == 0) {
      const bool prune_big = s > o.opacity_reset_interval;
      report.densify = DensifyAndPrune(o.densify, extent, prune_big, &state->rng, &g, &state->adam, &state->stats);
      report.densified = true;
    }
    // A reset needs steps after it to win the opacities back: none in the last
    // interval of the run (the Inria and quick schedules never reach that; a
    // short --steps would otherwise end on transparent Gaussians).
    if (o.opacity_reset_interval > 0 && s % o.opacity_reset_interval == 0 && s + o.opacity_reset_interval <= o.steps) {
      ResetOpacities(o.opacity_reset_value, &g, &state->adam);
      report.opacity_reset = true;
    }
  }
  state->step = s;
  report.num_gaussians = g.size();
  return report;
}

ViewEvaluation EvaluateView(const splat::GaussianSet& gaussians, const splat::RasterCamera& camera,
                            const fitting::ViewImage& target, const splat::RasterOptions& raster) {
  splat::RasterContext<float> context;
  splat::RasterOutput<float> output;
  splat::RasterizeForward(splat::ShInputs(gaussians), camera, raster, &context, &output);
  ViewEvaluation ev;
  ev.image = std::move(output.image);
  for (float& v : ev.image) v = std::clamp(v, 0.0f, 1.0f);
  const PlanarImageShape shape{3, camera.height, camera.width};
  ev.psnr = Psnr(shape, ev.image.data(), target.rgb.data());
  ev.ssim = Ssim<float>(shape, ev.image.data(), target.rgb.data());
  return ev;
}

}  // namespace carf::gs_train
