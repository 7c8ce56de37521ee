// The referring field's training loop, one step at a time: sample a query
// and its GCLA views, evaluate the objective, clip, and take an Adam step.
// Everything a step reads lives in TrainingSet (built by the train stage from
// a workspace, or by tests directly); everything it changes lives in
// TrainerState (what a checkpoint stores).
//
// Sampling, from the state's random engine (so --resume repeats it):
//   query  uniform over the queries with at least one masked training view
//          (queries_per_step distinct ones, in the order drawn)
//   views  --views 1: one of the query's masked views, uniform. Otherwise a
//          pair drawn uniformly from the query's valid pairs (both views
//          masked, overlap >= the threshold; the order by a coin flip), then
//          for --views N > 2 further views drawn uniformly among the masked
//          partners of the chosen ones; a query without a valid pair trains
//          on one view. Weights: the anchor pair_weight, the others share the rest.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "carf/fitting/adam.h"
#include "carf/fitting/random.h"
#include "carf/refer/objective.h"
#include "carf/refer/train_options.h"

namespace carf::refer {

struct TrainView {
  std::string name;        // image name in the model
  int width = 0, height = 0;
  RowVec<float> camera;    // standardised descriptor
  size_t pixels() const { return static_cast<size_t>(width) * static_cast<size_t>(height); }
};

struct TrainQuery {
  std::string id, text;
  int object = 0;                          // index into TrainingSet::objects
  Mat<float> words;                        // L x H word states
  std::vector<int> mask_views;             // training views with a pseudo mask
  std::vector<std::vector<uint8_t>> masks; // parallel to mask_views, 0..255, at the view's size
  std::vector<std::pair<int, int>> pairs;  // valid GCLA pairs (view indices, both in mask_views)
  // Parallel to mask_views: how far each pseudo mask agrees with the lifted
  // votes of all views (IoU, lift.h); empty = not measured (weights 1).
  std::vector<float> agreement;
};

// A query's lifted votes as the target of the vote terms (lift.h): its
// supported Gaussians, their votes and their support weights (mean 1). The
// trainer's renderer serves it as view views.size() + query (VoteViews).
struct VoteTarget {
  std::vector<uint32_t> ids;
  std::vector<float> vote, weight;
  size_t selected = 0;  // Gaussians the lift selects (vote > 0.5): the contrastive pool with --pool-votes
};

struct TrainingSet {
  Mat<float> positions;                    // N x 3, normalised
  std::vector<TrainView> views;            // the renderer's view ids are indices here
  std::vector<TrainQuery> queries;
  std::vector<std::string> objects;
  std::vector<Mat<float>> canonical;       // word states of the LERF canonical phrases
  std::vector<std::vector<int>> partners;  // per view: views paired with it (overlap >= threshold)
  std::vector<VoteTarget> votes;           // per query, for --lambda-vote / --warm-start (else empty)
};

struct TrainerState {
  int64_t step = 0;
  AlignedVector<float> params;
  // The exponential moving average of params (--ema; empty when off): what
  // the field is written with.
  AlignedVector<float> average;
  std::array<fitting::AdamMoments, kNumLrGroups> adam;
  fitting::Rng rng;
};

struct StepReport {
  int64_t step = 0;        // after the step
  std::vector<int> queries;             // the step's queries
  std::vector<std::vector<int>> views;  // per query: its GCLA views (anchor first)
  StepLosses losses;
  double vote = 0;         // the vote terms' mean BCE over the step's queries (0: none)
  bool warm = false;       // a warm-start step: vote terms only
  double grad_norm = 0;    // before clipping
  bool clipped = false;    // the gradient was scaled down to clip_norm
  double tau = 0;
};

// Fresh parameters and optimiser state for `layout`.
TrainerState InitialTrainerState(const FieldLayout& layout, uint64_t seed);

// A step's draw (queries, views, tau) and its problem, shared by Trainer and
// the CUDA trainer (device_trainer.h).
class StepSampler {
 public:
  // InputError when no query has a pseudo mask on a training view.
  StepSampler(const TrainOptions& options, const TrainingSet& data);
  // The step after `step`, drawn from rng: the report's step, tau, queries
  // and views, and *pb (pointing into the data and this sampler's targets).
  StepReport Sample(int64_t step, fitting::Rng& rng, StepProblem<float>* pb);

 private:
  std::vector<int> SampleViews(const TrainQuery& q, fitting::Rng& rng) const;

  TrainOptions options_;
  const TrainingSet* data_;
  std::vector<int> trainable_;  // queries with masks
  std::vector<int> voted_;      // those with lifted votes (the warm start's)
  std::vector<std::vector<float>> mask_buffers_;
  std::vector<int> objects_;
};

// Error naming the step, the term and the query when the report's loss or
// gradient norm is not finite.
void CheckStepFinite(const StepReport& report, const TrainingSet& data);
// The mean BCE of the step's vote terms (views >= num_views; 0 without any).
double MeanVoteBce(const StepProblem<float>& pb, const StepLosses& losses, size_t num_views);
// After a step's update, before state->step advances: the moving average of
// the parameters, started from the parameters the first time.
void UpdateAverage(const TrainOptions& options, TrainerState* state);
// Adam's options and the groups' learning rates for the step `step` (after it).
fitting::AdamOptions FieldAdamOptions();
std::array<double, kNumLrGroups> LearningRates(const TrainOptions& options, int64_t step);

class Trainer {
 public:
  Trainer(const FieldLayout& layout, const TrainOptions& options, const TrainingSet& data,
          LogitRenderer<float>& renderer, int num_blocks = 0);

  // One step. Throws Error naming the step and the loss when a loss or the
  // gradient is not finite; the state is then unchanged.
  StepReport Step(TrainerState* state);

  FieldObjective<float>& objective() { return objective_; }

 private:
  const FieldLayout* layout_;
  TrainOptions options_;
  const TrainingSet* data_;
  LogitRenderer<float>* renderer_;
  FieldObjective<float> objective_;
  StepSampler sampler_;
  AlignedVector<float> grads_;
};

}  // namespace carf::refer
