// How a field is trained (design notes §6; carf_train's flags). The model's
// own switches (--no-cam, --cam-fusion, --selection) live in FieldConfig.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

namespace carf::refer {

// How the pseudo masks are lifted onto the Gaussians (lift.h): the result of
// --method lift, and the votes behind the field's vote terms.
struct LiftOptions {
  // Rounds of re-voting: each mask weighted by the IoU of its view's mask with
  // the last votes' render there (0: FlashSplat's single vote).
  int revote = 1;
  // The queries of one object (queries.txt's third column) share their masks'
  // evidence: one vote per object (false: per query, FlashSplat's).
  bool pool_objects = true;
  int fit_steps = 0;     // Adam steps fitting the logits to the renders (FitLiftLogits); 0: +-1
  double fit_lr = 0.1;   // the fit's step, in logit units
  // InputError naming the flag.
  void Check() const;
  nlohmann::json ToJson() const;
};

struct TrainOptions {
  int64_t steps = 30000;
  int views = 2;               // GCLA views per step (1 = single-view ReferSplat)
  // Queries per step, each with its own GCLA views; the loss is their mean. 1
  // is the paper's step. More share one pass of the Gaussian branch (the
  // costly part on a CPU) among several queries.
  int queries_per_step = 1;
  double pair_weight = 0.5;    // alpha: the anchor view's share of L_2view
  double lambda_2view = 1.0;
  double lambda_con = 1.0;
  double lr_field = 2.5e-3;    // feature/position MLPs, interaction (and the features unless lr_features is set)
  double lr_features = -1;     // the per-Gaussian features; < 0: lr_field (the paper: one group)
  double lr_text = 1e-4;       // text MLP
  double lr_camera = 1e-4;     // camera MLP
  // Every rate follows a cosine from 1x at the first step to lr_final x at the
  // last (1 = constant, the paper's), after a linear warm-up from 0 over the
  // first lr_warmup steps (0 = none, the paper's).
  double lr_final = 1.0;
  int64_t lr_warmup = 0;
  // Vote terms (lift.h): the first warm_start_steps steps fit the logits under
  // the mean camera to the lifted votes (BCE weighted by support, no renders);
  // afterwards lambda_vote weighs the same term beside each query's views.
  int64_t warm_start_steps = 0;
  double lambda_vote = 0;
  bool vote_balance = false;  // the vote terms weigh selected and other Gaussians half each (else by support)
  // Each render view's weight times the IoU of its pseudo mask with the
  // votes' render there (views where the 2D segmenter failed count less).
  bool view_agreement = false;
  // The contrastive loss pools as many Gaussians as the query's lift selects
  // (instead of the top tau of all: an object is a few per cent of them).
  bool pool_votes = false;
  // The per-Gaussian features start from the votes' principal components
  // (lift.h FeaturesFromVotes) instead of 0 (the paper's).
  bool features_from_votes = false;
  // After training, each object whose trained queries' renders agree less
  // with their pseudo masks than the lift's do is answered by the lift
  // (lift_guard.h; the field still answers text it was not trained on).
  bool lift_guard = false;
  // Decay of the exponential moving average of the weights that the field is
  // written with (0 = off: the last step's weights, the paper's).
  double ema_decay = 0;
  double clip_norm = 1.0;      // global gradient norm; <= 0: off
  double tau = 0.1;            // contrastive top fraction: tau * decay^(step / tau_every), >= tau_floor
  double tau_decay = 0.6;
  int64_t tau_every = 2000;
  double tau_floor = 0.005;
  double min_overlap = 0.3;    // pairs below this covisibility overlap are not GCLA partners
  int max_side = 0;            // longest side of the training renders (0 = the undistorted size)
  uint64_t seed = 0;
  LiftOptions lift;            // the votes of the vote terms (used when uses_votes())

  static TrainOptions Paper() { return {}; }
  // Small scenes on a CPU: see docs/refer.md for the measurements behind it.
  static TrainOptions Quick();

  double TauAt(int64_t step) const;  // step counts from 0
  double LrScaleAt(int64_t step) const;  // step counts from 1
  double features_lr() const { return lr_features < 0 ? lr_field : lr_features; }
  bool uses_votes() const { return warm_start_steps > 0 || lambda_vote > 0 || view_agreement || pool_votes ||
                                      features_from_votes || lift_guard; }
  // InputError naming the flag.
  void Check() const;
  nlohmann::json ToJson() const;
};

}  // namespace carf::refer
