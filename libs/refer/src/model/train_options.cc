#include "carf/refer/train_options.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"

namespace carf::refer {

TrainOptions TrainOptions::Quick() {
  // Small scenes on a CPU; the measurements behind each choice are in
  // docs/refer.md ("The quick preset").
  TrainOptions o;
  o.steps = 150;
  o.queries_per_step = 8;
  o.lr_field = 1e-2;
  o.features_from_votes = true;
  o.pool_votes = true;
  o.lambda_con = 0.1;
  o.ema_decay = 0.95;
  o.lift_guard = true;
  o.view_agreement = true;  // the field is hurt by the masks' errors far more than the lift (the ceiling runs)
  return o;
}

double TrainOptions::TauAt(int64_t step) const {
  const double t = tau * std::pow(tau_decay, static_cast<double>(step / std::max<int64_t>(1, tau_every)));
  return std::max(t, tau_floor);
}

double TrainOptions::LrScaleAt(int64_t step) const {
  const double warm = lr_warmup > 0 && step < lr_warmup ? static_cast<double>(std::max<int64_t>(step, 1)) /
                                                             static_cast<double>(lr_warmup)
                                                       : 1.0;
  if (lr_final == 1.0 || steps <= 1) return warm;
  const double t = static_cast<double>(std::clamp<int64_t>(step - 1, 0, steps - 1)) / static_cast<double>(steps - 1);
  return warm * (lr_final + (1.0 - lr_final) * 0.5 * (1.0 + std::cos(3.14159265358979323846 * t)));
}

void TrainOptions::Check() const {
  if (steps < 1) ThrowInput("--steps must be at least 1 (got {})", steps);
  if (views < 1 || views > 8) ThrowInput("--views must be in 1..8 (got {})", views);
  if (queries_per_step < 1 || queries_per_step > 64) {
    ThrowInput("--queries-per-step must be in 1..64 (got {})", queries_per_step);
  }
  if (!(pair_weight > 0 && pair_weight <= 1)) ThrowInput("--pair-weight must be in (0, 1] (got {})", pair_weight);
  if (!(lambda_2view >= 0) || !(lambda_con >= 0) || lambda_2view + lambda_con <= 0) {
    ThrowInput("--lambda-2view and --lambda-con must be non-negative, not both zero");
  }
  for (double lr : {lr_field, features_lr(), lr_text, lr_camera}) {
    if (!(lr >= 0) || !std::isfinite(lr)) ThrowInput("learning rates must be finite and non-negative");
  }
  if (!(lr_final > 0 && lr_final <= 1)) ThrowInput("--lr-final must be in (0, 1] (got {})", lr_final);
  if (!(tau > 0 && tau <= 1) || !(tau_floor > 0) || !(tau_decay > 0 && tau_decay <= 1) || tau_every < 1) {
    ThrowInput("bad contrastive pooling schedule (tau in (0, 1], decay in (0, 1], floor > 0, every >= 1)");
  }
  if (!(min_overlap >= 0 && min_overlap <= 1)) ThrowInput("--min-overlap must be in [0, 1]");
  if (max_side < 0) ThrowInput("--max-side must be >= 0");
  if (lr_warmup < 0) ThrowInput("--lr-warmup must be >= 0");
  if (warm_start_steps < 0 || warm_start_steps >= steps) {
    ThrowInput("--warm-start must be in [0, --steps) (got {} of {} steps)", warm_start_steps, steps);
  }
  if (!(lambda_vote >= 0) || !std::isfinite(lambda_vote)) ThrowInput("--lambda-vote must be finite and >= 0");
  if (!(ema_decay >= 0 && ema_decay < 1)) ThrowInput("--ema must be in [0, 1) (got {})", ema_decay);
  lift.Check();
}

void LiftOptions::Check() const {
  if (revote < 0) ThrowInput("--lift-revote must be >= 0");
  if (fit_steps < 0) ThrowInput("--lift-fit must be >= 0");
  if (!(fit_lr > 0) || !std::isfinite(fit_lr)) ThrowInput("--lift-fit-lr must be finite and > 0");
}

nlohmann::json LiftOptions::ToJson() const {
  return {{"revote", revote}, {"pool", pool_objects ? "object" : "query"}, {"fit_steps", fit_steps}, {"fit_lr", fit_lr}};
}

nlohmann::json TrainOptions::ToJson() const {
  nlohmann::json j = {{"steps", steps},         {"views", views},  {"queries_per_step", queries_per_step},           {"pair_weight", pair_weight},
          {"lambda_2view", lambda_2view}, {"lambda_con", lambda_con}, {"lr_field", lr_field}, {"lr_features", features_lr()},
          {"lr_warmup", lr_warmup}, {"warm_start_steps", warm_start_steps}, {"lambda_vote", lambda_vote}, {"vote_balance", vote_balance},
          {"view_agreement", view_agreement}, {"ema_decay", ema_decay}, {"pool_votes", pool_votes}, {"init_features", features_from_votes ? "votes" : "zero"}, {"lift_guard", lift_guard},
          {"lr_text", lr_text},     {"lr_camera", lr_camera},   {"lr_final", lr_final}, {"clip_norm", clip_norm},
          {"tau", tau},             {"tau_decay", tau_decay},   {"tau_every", tau_every},
          {"tau_floor", tau_floor}, {"min_overlap", min_overlap}, {"max_side", max_side},
          {"seed", seed}};
  if (uses_votes()) j["lift"] = lift.ToJson();  // the votes the vote terms use
  return j;
}

}  // namespace carf::refer
