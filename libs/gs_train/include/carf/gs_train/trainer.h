// One RGB 3DGS training step and the state it advances.
//
// TrainerState is everything a bit-for-bit resume needs: the parameters, the
// optimiser's moments and step counts, densification statistics, the random
// engine and the view order. TrainStep follows the Inria reference's loop
// (train.py) for one 1-based iteration s = state.step + 1:
//   1. raise the SH degree when s % sh_degree_interval == 0 (up to the max)
//   2. render the view, loss (1 - l) L1 + l (1 - SSIM), backward
//   3. Adam step of every group (position rate decayed for step s)
//   4. when s < densify_until: gather 2D gradient statistics; when also
//      s > densify_from and s % densify_interval == 0, densify and prune
//      (oversized pruning once s > opacity_reset_interval); when
//      s % opacity_reset_interval == 0, reset opacities
// (The reference densifies before its optimiser step and leaves the new
// Gaussians unstepped for that iteration; here the step comes first, so every
// Gaussian is stepped every iteration.)
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "carf/fitting/random.h"
#include "carf/fitting/training_views.h"
#include "carf/gs_train/densify.h"
#include "carf/gs_train/param_groups.h"
#include "carf/gs_train/pretrain_options.h"
#include "carf/splat/gaussians.h"
#include "carf/splat/rasterizer.h"

namespace carf::gs_train {

namespace detail {
struct DeviceTrainer;
}  // namespace detail

struct TrainerState {
  int64_t step = 0;  // completed iterations
  splat::GaussianSet gaussians;
  AdamState adam;
  DensifyStats stats;
  fitting::Rng rng;
  std::vector<uint32_t> view_order;  // current permutation of the training views
  uint64_t view_cursor = 0;          // next position in view_order

  // Sizes the optimiser state and statistics to the Gaussians (fresh).
  void Initialise(splat::GaussianSet initial, uint64_t seed);
};

// Scratch reused across steps (no state that matters for resuming).
struct TrainScratch {
  splat::RasterContext<float> context;
  splat::RasterOutput<float> output;
  splat::RasterGradients<float> grads;
  std::vector<float> image_grad;
  splat::RasterOptions raster;  // raster.device = kCuda: the steps run on the GPU (below)
  // The GPU's copy of the state's arrays while training on CUDA (opaque here:
  // src/cuda/device_trainer.cc).
  std::shared_ptr<detail::DeviceTrainer> device;
};

// With scratch.raster.device = kCuda, TrainStep keeps the parameters, the Adam
// moments and the densification statistics on the GPU between steps: the
// scalars of `state` (step, random engine, view order, Adam step counts) are
// current after every step, its arrays only after this call. Call it before
// reading or saving them (evaluation, checkpoints, the final model); a no-op
// when nothing is on the device. Training continues from either copy.
void SyncTrainerState(TrainScratch* scratch, TrainerState* state);

struct StepReport {
  int64_t step = 0;
  double loss = 0, l1 = 0, ssim = 0, psnr = 0;
  size_t num_gaussians = 0;
  bool densified = false;
  DensifyResult densify;
  bool opacity_reset = false;
};

// The next training view (an index into [0, num_views)): the views in a
// random order, reshuffled after each pass, as the reference's camera stack.
size_t NextTrainView(size_t num_views, TrainerState* state);

// True when no value is NaN or infinite (TrainStep's check of every gradient;
// runs on the thread pool).
bool AllFinite(const std::vector<float>& values);

// One iteration on `target` seen by `camera`. Throws carf::Error naming the
// step when the loss or a gradient is NaN/inf (parameters are then not updated).
StepReport TrainStep(const TrainOptions& options, double scene_extent, const splat::RasterCamera& camera,
                     const fitting::ViewImage& target, TrainerState* state, TrainScratch* scratch);

struct ViewEvaluation {
  double psnr = 0, ssim = 0;
  std::vector<float> image;  // 3 x H x W, clamped to [0, 1]
};
ViewEvaluation EvaluateView(const splat::GaussianSet& gaussians, const splat::RasterCamera& camera,
                            const fitting::ViewImage& target, const splat::RasterOptions& raster);

}  // namespace carf::gs_train
