// Options of RGB 3DGS pretraining. Defaults are the Inria reference's
// (gaussian-splatting, arguments/__init__.py); Quick() is a preset for small
// scenes and CPUs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/fitting/adam.h"
#include "carf/fitting/training_views.h"
#include "carf/gs_train/densify.h"
#include "carf/gs_train/init_gaussians.h"

namespace carf::gs_train {

struct LearningRates {
  double position_init = 1.6e-4;   // x scene extent
  double position_final = 1.6e-6;  // x scene extent, reached at position_decay_steps
  int64_t position_decay_steps = 30000;
  double sh_dc = 2.5e-3;           // features_dc
  double sh_rest_divisor = 20.0;   // features_rest use sh_dc / this
  double opacity = 0.05;
  double scale = 5e-3;
  double rotation = 1e-3;

  // The reference's exponential (log-linear) decay of the position rate.
  double Position(int64_t step, double scene_extent) const;
};

struct TrainOptions {
  int64_t steps = 30000;
  double ssim_lambda = 0.2;        // loss = (1 - l) L1 + l (1 - SSIM)
  int max_sh_degree = 3;
  int64_t sh_degree_interval = 1000;  // raise the SH degree every this many steps
  int64_t densify_from = 500;
  int64_t densify_until = 15000;
  int64_t densify_interval = 100;
  int64_t opacity_reset_interval = 3000;
  double opacity_reset_value = 0.01;
  std::vector<double> background = {0, 0, 0};  // RGB composited behind the Gaussians
  uint64_t seed = 0;
  // Coarse-to-fine (OpenSplat's --num-downscales / --resolution-schedule):
  // train at 1 / 2^d of the training resolution with
  // d = max(0, num_downscales - step / resolution_schedule). 0 = off (the
  // reference trains at full resolution throughout).
  int num_downscales = 0;
  int64_t resolution_schedule = 250;
  LearningRates lr;
  fitting::AdamOptions adam;
  DensifyOptions densify;
  InitOptions init;
};

struct PretrainOptions {
  fitting::ViewLoadOptions views;
  TrainOptions train;
  int64_t checkpoint_every = 1000;  // steps between checkpoints (0 = only at the end / on interrupt)
  int64_t log_every = 10;           // steps between CSV log rows
  std::vector<int64_t> eval_steps = {7000, 30000};  // held-out evaluation (also always at the end)
  bool save_test_renders = true;

  // The downscale exponent d of TrainOptions' coarse-to-fine schedule at a step (1-based).
  int DownscaleLevel(int64_t step) const;

  // Throws InputError naming the first bad value.
  void Check() const;
  nlohmann::json ToJson() const;

  // The Inria defaults (30k steps).
  static PretrainOptions Default() { return PretrainOptions(); }
  // Small scenes and CPUs: see Quick() in pretrain_options.cc and docs/gs_train.md.
  static PretrainOptions Quick();
};

}  // namespace carf::gs_train
