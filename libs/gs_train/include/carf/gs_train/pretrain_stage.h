// The workspace stage "pretrain" (carf_pretrain): RGB 3DGS training on
// ws/colmap/undistorted/{images,sparse}.
//
// Outputs (swapped in together as ws/gaussians/ on success):
//   gaussians/point_cloud.ply        Inria PLY layout
//   gaussians/metrics.json           PSNR/SSIM per held-out view (+ means), per evaluation step
//   gaussians/renders/<name>.png     renders of the held-out views
//   gaussians/log.csv                step, loss, l1, ssim, psnr (training view), gaussians,
//                                    seconds since the start of the run that made the row
//   gaussians/checkpoint/state.bin   full state for --resume (checkpoint_io.h)
// While training, checkpoints (and the log so far) are replaced atomically in
// ws/gaussians/checkpoint/ every checkpoint_every steps and on interruption,
// so a killed run leaves the last good checkpoint and the previous outputs.
// Bad input (InputError, nothing written): no sparse model, an image missing
// on disk or of a size other than its camera's, no training view, a
// checkpoint that does not match on --resume.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "carf/gs_train/pretrain_options.h"
#include "carf/gs_train/trainer.h"

namespace carf::gs_train {

namespace fs = std::filesystem;

inline constexpr const char* kPretrainStageName = "pretrain";

struct PretrainStageOptions {
  fs::path workspace;
  PretrainOptions pretrain;
  bool resume = false;  // continue from gaussians/checkpoint/state.bin
  bool force = false;   // retrain even when up to date (with test_views_file: re-split)
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
  // --test-views: held-out image names, recorded in workspace.json by the
  // first stage that receives them (core/test_split.h); empty: the recorded
  // split, else every pretrain.views.test_every-th image.
  fs::path test_views_file;
  splat::RasterDevice device = splat::RasterDevice::kCpu;
  // Polled once per step: when it becomes true, a checkpoint is saved and the
  // stage returns with interrupted = true.
  const std::atomic<bool>* stop_requested = nullptr;
  // Called after every step with the report and the seconds of this run.
  std::function<void(const StepReport&, double)> on_step;
};

struct ViewMetric {
  std::string name;
  double psnr = 0, ssim = 0;
};

struct PretrainStageResult {
  bool skipped_up_to_date = false;
  bool interrupted = false;
  int64_t start_step = 0, final_step = 0;
  size_t num_train_views = 0, num_test_views = 0, num_gaussians = 0;
  bool random_init = false;
  double seconds = 0;
  std::vector<ViewMetric> test_metrics;  // at the final step
  double mean_psnr = 0, mean_ssim = 0;
  fs::path checkpoint_path;
};

PretrainStageResult RunPretrainStage(const PretrainStageOptions& options);

std::string FormatPretrainSummary(const PretrainStageResult& result);

}  // namespace carf::gs_train
