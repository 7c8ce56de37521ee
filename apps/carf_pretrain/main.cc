// carf_pretrain: RGB 3DGS pretraining on the workspace's undistorted COLMAP
// model (docs/gs_train.md). Writes WS/gaussians/.
#include <atomic>
#include <algorithm>
#include <csignal>
#include <iostream>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/flag_override.h"
#include "carf/core/log.h"
#include "carf/core/progress.h"
#include "carf/gs_train/pretrain_stage.h"
#include "carf/splat/device_raster.h"

namespace {

std::atomic<bool> g_stop{false};

extern "C" void OnSigint(int) { g_stop.store(true); }

template <typename T>
using Override = carf::FlagOverride<T>;

int RunPretrain(int argc, char** argv) {
  // Installed first: a Ctrl-C at any point of a long run saves and exits.
  std::signal(SIGINT, OnSigint);
  CLI::App app{"Train RGB 3D Gaussians (3DGS, Inria defaults) on WS/colmap/undistorted; writes "
               "WS/gaussians/{point_cloud.ply,metrics.json,renders/,log.csv,checkpoint/}."};
  carf::CommonFlags common;
  std::string workspace, device = "auto";
  bool quick = false, resume = false, force = false, no_renders = false, check = false;
  Override<int64_t> steps, densify_from, densify_until, densify_interval, opacity_reset, sh_interval,
      checkpoint_every, log_every, resolution_schedule, position_lr_steps;
  Override<double> images_scale, grad_threshold, prune_opacity, ssim_lambda, position_lr_final;
  Override<int> max_side, test_every, sh_degree, num_downscales;
  Override<size_t> max_gaussians, max_cached;
  Override<uint64_t> seed;
  Override<std::vector<int64_t>> eval_at;
  app.add_option("-w,--workspace", workspace, "Workspace folder")->required();
  app.add_flag("--quick", quick,
               "Preset for small scenes and CPUs: 2000 steps, max side 800, densify 100..1500, SH every 250, "
               "no opacity reset (interval 3000), position rate decaying over 30000 steps, coarse-to-fine over the "
               "first 400 steps, at most 150k Gaussians "
               "(explicit flags override it)");
  steps.Add(app, "--steps", "Training steps (default 30000; quick 2000)");
  images_scale.Add(app, "--images-scale", "Divide image sizes by this (>= 1; default 1)");
  max_side.Add(app, "--max-side", "Longest image side after scaling, 0 = no limit (default 1600; quick 800)");
  test_every.Add(app, "--test-every", "Hold out every n-th image by sorted name, 0 = none (default 8)");
  max_cached.Add(app, "--max-cached-images", "Decoded images kept in memory (default 64)");
  num_downscales.Add(app, "--num-downscales",
                     "Coarse-to-fine: start at 1 / 2^N of the resolution, 0 = off (default 0; quick 2)");
  resolution_schedule.Add(app, "--resolution-schedule",
                          "Coarse-to-fine: halve the downscale every this many steps (default 250; quick 200)");
  sh_degree.Add(app, "--sh-degree", "Largest SH degree, 0..3 (default 3)");
  sh_interval.Add(app, "--sh-interval", "Raise the SH degree every this many steps (default 1000)");
  densify_from.Add(app, "--densify-from", "First densification step (default 500)");
  densify_until.Add(app, "--densify-until", "No densification from this step on (default 15000)");
  densify_interval.Add(app, "--densify-interval", "Steps between densifications (default 100)");
  grad_threshold.Add(app, "--densify-grad-threshold", "Mean 2D gradient (NDC units) to clone/split (default 2e-4)");
  prune_opacity.Add(app, "--prune-opacity", "Prune below this opacity (default 0.005)");
  max_gaussians.Add(app, "--max-gaussians", "Cap on the number of Gaussians, 0 = none (default 0; quick 150000)");
  opacity_reset.Add(app, "--opacity-reset-interval",
                    "Reset opacities every this many steps, none in the last interval of the run (default 3000: "
                    "none in quick's 2000 steps)");
  position_lr_final.Add(app, "--position-lr-final",
                        "Position learning rate (x scene extent) reached at --position-lr-steps (default 1.6e-6)");
  position_lr_steps.Add(app, "--position-lr-steps",
                        "Steps over which the position rate decays from 1.6e-4 to --position-lr-final "
                        "(default: the run's steps; quick 30000)");
  ssim_lambda.Add(app, "--ssim-lambda", "Weight of D-SSIM in the loss (default 0.2)");
  seed.Add(app, "--seed", "Random seed (default 0)");
  eval_at.Add(app, "--eval-at",
              "Steps at which to evaluate the held-out views, comma-separated (default 7000,30000; quick none); "
              "always also at the end");
  eval_at.option->delimiter(',');
  checkpoint_every.Add(app, "--checkpoint-every", "Steps between checkpoints, 0 = only at the end (default 1000)");
  log_every.Add(app, "--log-every", "Steps between rows of gaussians/log.csv (default 10)");
  std::string test_views;
  app.add_option("--test-views", test_views,
                 "Held-out image names, one a line; recorded in workspace.json for every later stage "
                 "(default: the recorded split, else --test-every)");
  app.add_flag("--resume", resume, "Continue from WS/gaussians/checkpoint/state.bin (same flags; --steps may grow)");
  app.add_flag("--force", force, "Retrain even when the outputs are up to date");
  app.add_flag("--check", check, "Print whether the stage is up to date (exit 0) or would run and why (exit 3); change nothing");
  app.add_flag("--no-renders", no_renders, "Do not save renders of the held-out views");
  app.add_option("--device", device, "cpu, cuda or auto")->capture_default_str();
  common.Add(app);
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  common.Apply();

  carf::gs_train::PretrainStageOptions options;
  options.workspace = workspace;
  options.resume = resume;
  options.force = force;
  options.check = check;
  options.test_views_file = test_views;
  options.device = carf::splat::ResolveRasterDevice(device);
  carf::gs_train::PretrainOptions& p = options.pretrain;
  p = quick ? carf::gs_train::PretrainOptions::Quick() : carf::gs_train::PretrainOptions::Default();
  carf::gs_train::TrainOptions& t = p.train;
  steps.ApplyTo(&t.steps);
  if (steps.option->count() > 0 && !quick) p.eval_steps = {7000, t.steps};
  // Without --quick the position rate decays over the run, as the reference's
  // over its 30k steps; the quick preset keeps the 30k horizon for any --steps.
  if (steps.option->count() > 0 && !quick) t.lr.position_decay_steps = std::max<int64_t>(t.steps, 1);
  images_scale.ApplyTo(&p.views.downscale);
  max_side.ApplyTo(&p.views.max_side);
  test_every.ApplyTo(&p.views.test_every);
  max_cached.ApplyTo(&p.views.max_cached_images);
  sh_degree.ApplyTo(&t.max_sh_degree);
  num_downscales.ApplyTo(&t.num_downscales);
  resolution_schedule.ApplyTo(&t.resolution_schedule);
  sh_interval.ApplyTo(&t.sh_degree_interval);
  densify_from.ApplyTo(&t.densify_from);
  densify_until.ApplyTo(&t.densify_until);
  densify_interval.ApplyTo(&t.densify_interval);
  grad_threshold.ApplyTo(&t.densify.grad_threshold);
  prune_opacity.ApplyTo(&t.densify.min_opacity);
  max_gaussians.ApplyTo(&t.densify.max_gaussians);
  opacity_reset.ApplyTo(&t.opacity_reset_interval);
  position_lr_final.ApplyTo(&t.lr.position_final);
  position_lr_steps.ApplyTo(&t.lr.position_decay_steps);
  ssim_lambda.ApplyTo(&t.ssim_lambda);
  seed.ApplyTo(&t.seed);
  checkpoint_every.ApplyTo(&p.checkpoint_every);
  log_every.ApplyTo(&p.log_every);
  eval_at.ApplyTo(&p.eval_steps);
  if (no_renders) p.save_test_renders = false;
  p.Check();

  // The bar counts this run's steps, so its rate and ETA stay right after --resume.
  carf::ProgressBar bar("pretrain", t.steps);
  std::optional<int64_t> first_step;
  options.stop_requested = &g_stop;
  options.on_step = [&](const carf::gs_train::StepReport& r, double) {
    if (!first_step) {
      first_step = r.step - 1;
      bar.SetTotal(t.steps - *first_step);
    }
    bar.Set(r.step - *first_step);
    bar.SetStatus(fmt::format("step {} loss {:.4f} PSNR {:.2f} #G {}", r.step, r.loss, r.psnr, r.num_gaussians));
  };
  const carf::gs_train::PretrainStageResult result = carf::gs_train::RunPretrainStage(options);
  bar.Finish();
  std::cout << carf::gs_train::FormatPretrainSummary(result) << std::flush;
  return result.interrupted ? 130 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_pretrain", [&] { return RunPretrain(argc, argv); });
}
