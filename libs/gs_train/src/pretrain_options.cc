#include "carf/gs_train/pretrain_options.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"

namespace carf::gs_train {

double LearningRates::Position(int64_t step, double scene_extent) const {
  const double t = position_decay_steps > 0
                       ? std::clamp(static_cast<double>(step) / static_cast<double>(position_decay_steps), 0.0, 1.0)
                       : 1.0;
  const double lr = std::exp(std::log(position_init) * (1 - t) + std::log(position_final) * t);
  return lr * scene_extent;
}

int PretrainOptions::DownscaleLevel(int64_t step) const {
  const TrainOptions& t = train;
  if (t.num_downscales <= 0) return 0;
  const int64_t done = std::max<int64_t>(step - 1, 0) / t.resolution_schedule;
  return static_cast<int>(std::max<int64_t>(0, t.num_downscales - done));
}

void PretrainOptions::Check() const {
  const TrainOptions& t = train;
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (t.steps < 1) ThrowInput("--steps must be >= 1 (got {})", t.steps);
  if (!(t.ssim_lambda >= 0 && t.ssim_lambda <= 1)) ThrowInput("--ssim-lambda must be in [0, 1] (got {})", t.ssim_lambda);
  if (t.max_sh_degree < 0 || t.max_sh_degree > 3) ThrowInput("--sh-degree must be in 0..3 (got {})", t.max_sh_degree);
  if (t.sh_degree_interval < 1) ThrowInput("--sh-interval must be >= 1");
  if (t.densify_interval < 1) ThrowInput("--densify-interval must be >= 1");
  if (t.num_downscales < 0 || t.num_downscales > 4) ThrowInput("--num-downscales must be in 0..4 (got {})", t.num_downscales);
  if (t.resolution_schedule < 1) ThrowInput("--resolution-schedule must be >= 1 (got {})", t.resolution_schedule);
  if (t.densify_from < 0 || t.densify_until < 0) ThrowInput("--densify-from/--densify-until must be >= 0");
  if (t.lr.position_decay_steps < 1) ThrowInput("--position-lr-steps must be >= 1 (got {})", t.lr.position_decay_steps);
  if (t.opacity_reset_interval < 0) ThrowInput("--opacity-reset-interval must be >= 0");
  if (!(t.opacity_reset_value > 0 && t.opacity_reset_value < 1)) ThrowInput("opacity reset value must be in (0, 1)");
  if (t.background.size() != 3) ThrowInput("background must have 3 values");
  const LearningRates& lr = t.lr;
  for (double v : {lr.position_init, lr.position_final, lr.sh_dc, lr.sh_rest_divisor, lr.opacity, lr.scale, lr.rotation}) {
    if (!positive(v)) ThrowInput("learning rates must be positive and finite (got {})", v);
  }
  if (!(t.adam.beta1 >= 0 && t.adam.beta1 < 1 && t.adam.beta2 >= 0 && t.adam.beta2 < 1 && t.adam.epsilon > 0)) {
    ThrowInput("Adam needs beta1, beta2 in [0, 1) and epsilon > 0");
  }
  const DensifyOptions& d = t.densify;
  if (!positive(d.grad_threshold)) ThrowInput("--densify-grad-threshold must be positive (got {})", d.grad_threshold);
  if (!positive(d.percent_dense)) ThrowInput("percent_dense must be positive");
  if (!(d.split_scale_divisor > 1)) ThrowInput("split scale divisor must be > 1");
  if (d.split_children < 2) ThrowInput("a split needs at least 2 children");
  if (!(d.min_opacity >= 0 && d.min_opacity < 1)) ThrowInput("--prune-opacity must be in [0, 1)");
  if (!positive(d.max_world_scale)) ThrowInput("max world scale must be positive");
  if (d.max_screen_radius < 0) ThrowInput("max screen radius must be >= 0");
  if (views.downscale < 1 || !std::isfinite(views.downscale)) ThrowInput("--images-scale must be >= 1 (got {})", views.downscale);
  if (views.max_side < 0) ThrowInput("--max-side must be >= 0");
  if (views.test_every < 0) ThrowInput("--test-every must be >= 0");
  if (views.max_cached_images < 1) ThrowInput("--max-cached-images must be >= 1");
  if (checkpoint_every < 0) ThrowInput("--checkpoint-every must be >= 0");
  if (log_every < 1) ThrowInput("--log-every must be >= 1");
  for (int64_t e : eval_steps) {
    if (e < 1) ThrowInput("--eval-at steps must be >= 1 (got {})", e);
  }
}

nlohmann::json PretrainOptions::ToJson() const {
  const TrainOptions& t = train;
  return {{"steps", t.steps},
          {"ssim_lambda", t.ssim_lambda},
          {"max_sh_degree", t.max_sh_degree},
          {"sh_degree_interval", t.sh_degree_interval},
          {"densify_from", t.densify_from},
          {"densify_until", t.densify_until},
          {"densify_interval", t.densify_interval},
          {"densify_grad_threshold", t.densify.grad_threshold},
          {"prune_opacity", t.densify.min_opacity},
          {"max_gaussians", t.densify.max_gaussians},
          {"opacity_reset_interval", t.opacity_reset_interval},
          {"seed", t.seed},
          {"num_downscales", t.num_downscales},
          {"resolution_schedule", t.resolution_schedule},
          {"lr", {{"position_init", t.lr.position_init}, {"position_final", t.lr.position_final},
                  {"position_decay_steps", t.lr.position_decay_steps}, {"sh_dc", t.lr.sh_dc},
                  {"sh_rest_divisor", t.lr.sh_rest_divisor}, {"opacity", t.lr.opacity},
                  {"scale", t.lr.scale}, {"rotation", t.lr.rotation}}},
          {"test_every", views.test_every},
          {"images_scale", views.downscale},
          {"max_side", views.max_side}};
}

// Sized on fern (17 training / 3 held-out views at 504x378) for a 2-core CPU:
// 2000 steps with the reference's schedule compressed (densify 100..1500 every
// 100, SH degree every 250), the first 400 steps coarse to fine (1/4, then 1/2
// resolution), at most 150k Gaussians. Two things stay the reference's (issue
// 24): the opacity reset interval (3000, which a 2000-step run never reaches;
// a reset at 1000 left too few steps to win the opacities back) and the
// position rate's decay over 30000 steps (decayed over 2000 it froze the
// positions while densification still ran). docs/gs_train.md, "The quick
// preset: ablation on fern", has the measurements behind it.
PretrainOptions PretrainOptions::Quick() {
  PretrainOptions o;
  o.views.downscale = 1.0;
  o.views.max_side = 800;
  TrainOptions& t = o.train;
  t.steps = 2000;
  t.lr.position_decay_steps = 30000;  // the reference's horizon: 1.6e-4 -> 1.18e-4 x extent at step 2000
  t.sh_degree_interval = 250;
  t.densify_from = 100;
  t.densify_until = 1500;
  t.densify_interval = 100;
  t.opacity_reset_interval = 3000;  // none within the 2000 steps
  t.num_downscales = 2;
  t.resolution_schedule = 200;
  t.densify.max_gaussians = 150000;
  o.checkpoint_every = 500;
  o.eval_steps = {};
  return o;
}

}  // namespace carf::gs_train
