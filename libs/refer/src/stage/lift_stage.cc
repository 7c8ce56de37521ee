// carf_train --method lift: the train stage's inputs, lifted onto the
// Gaussians in closed form (lift.h) and written as field/ (field_io.h).
#include <chrono>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/core/stage.h"
#include "carf/core/workspace_layout.h"
#include "carf/refer/field_io.h"
#include "carf/refer/lift.h"
#include "carf/refer/view_renderer.h"
#include "train_inputs.h"

namespace carf::refer {

namespace {

using nlohmann::json;

// Queries whose votes carry evidence: masks on training views and some
// Gaussian visible in them. The others are named in `unsupported`.
std::vector<size_t> SupportedQueries(const TrainingSet& set, const std::vector<QueryVotes>& votes,
                                     std::vector<std::string>* unsupported) {
  std::vector<size_t> kept;
  for (size_t q = 0; q < set.queries.size(); ++q) {
    if (set.queries[q].mask_views.empty()) continue;  // named by the loader (no mask on a training view)
    if (votes[q].total_support() > 0) {
      kept.push_back(q);
      continue;
    }
    unsupported->push_back(set.queries[q].id);
    log::Warn("lift: query {} (\"{}\") has no support: no Gaussian is visible in its {} masked views; skipped",
              set.queries[q].id, set.queries[q].text, set.queries[q].mask_views.size());
  }
  return kept;
}

// The lift once its inputs are loaded: decide, vote, commit.
TrainStageResult LiftInWorkspace(TrainInputs& in, const TrainStageOptions& options, StageRun& run) {
  auto elapsed = [&] { return run.Seconds(); };
  Workspace& ws = in.ws;
  const TrainingData& data = in.data;

  TrainStageResult result;
  result.method = TrainMethod::kLift;
  result.num_gaussians = data.gaussians.size();
  result.num_train_views = data.set.views.size();
  result.num_test_views = in.split.test_views.size();
  result.num_queries = data.set.queries.size();
  result.num_masks = data.num_masks;
  result.skipped_queries = data.skipped_queries;
  result.field_dir = ws.Path(layout::kFieldDir);

  options.train.lift.Check();
  const json flags = {{"method", "lift"}, {"max_side", options.train.max_side}, {"lift", options.train.lift.ToJson()}};
  if (run.UpToDate(in.inputs, flags, ws.Path(layout::kFieldConfig), options.force, options.check)) {
    result.skipped_up_to_date = true;
    return result;
  }

  const double load_seconds = elapsed();
  ViewRenderer renderer(data.gaussians, data.cameras, options.device);
  // The fit and the re-votes render every masked view repeatedly: captured
  // weights when they fit (captured from CPU passes only; on the GPU the
  // rasterizer serves every pass).
  const bool renders_again = options.train.lift.revote > 0 || options.train.lift.fit_steps > 0;
  if (renders_again && options.device == splat::RasterDevice::kCpu) {
    std::vector<int> views(data.set.views.size());
    for (size_t v = 0; v < views.size(); ++v) views[v] = static_cast<int>(v);
    renderer.CaptureWeights(views, CacheBudgetBytes(options.cache_mb));
  }
  const std::vector<QueryVotes> votes = Lift(data.set, renderer, options.train.lift);
  const std::vector<size_t> kept = SupportedQueries(data.set, votes, &result.unsupported_queries);
  if (kept.empty()) {
    ThrowInput("{}: no query has lifted votes (no masked training view sees a Gaussian); nothing to write",
               ws.root().string());
  }
  result.num_trained_queries = kept.size();
  const double lift_seconds = elapsed() - load_seconds;

  FieldFiles field;
  field.lift = true;
  field.num_gaussians = data.gaussians.size();
  field.camera_stats = data.camera_stats;
  field.positions = data.positions;
  field.info = BaseFieldInfo(in, kept);
  json selected = json::object();
  for (size_t q : kept) {
    field.lift_vote.insert(field.lift_vote.end(), votes[q].vote.begin(), votes[q].vote.end());
    field.lift_support.insert(field.lift_support.end(), votes[q].support.begin(), votes[q].support.end());
    if (!votes[q].logit.empty()) field.lift_logit.insert(field.lift_logit.end(), votes[q].logit.begin(), votes[q].logit.end());
    size_t count = 0;
    for (float l : LiftLogits(votes[q])) count += l > 0;
    selected[data.set.queries[q].id] = count;
  }
  field.info["lift"] = {{"threshold", kLiftThreshold},
                        {"seconds", lift_seconds},
                        {"selected_gaussians", selected},
                        {"unsupported_queries", result.unsupported_queries},
                        {"options", options.train.lift.ToJson()},
                        {"max_side", options.train.max_side}};
  WriteField(run.Staged(layout::kFieldDir), field);
  const json results = {{"method", "lift"},
                        {"queries", kept.size()},
                        {"lift_seconds", lift_seconds},
                        {"num_gaussians", result.num_gaussians}};
  result.seconds = run.Commit({layout::kFieldDir}, flags, in.inputs, results);
  log::Info("lift: {} queries over {} training views in {:.1f} s (after {:.1f} s loading)", kept.size(),
            data.set.views.size(), lift_seconds, load_seconds);
  return result;
}

}  // namespace

TrainStageResult RunLiftStage(const TrainStageOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (options.resume) ThrowInput("--method lift: --resume continues a training; the lift has none");
  if (options.train.max_side < 0) ThrowInput("--max-side must be >= 0");
  TrainInputs in = LoadTrainInputs(options, /*need_pairs=*/false);
  StageRun run(in.ws, kTrainStageName, start);
  return RecordingFailure(in.ws, kTrainStageName, [&] { return LiftInWorkspace(in, options, run); });
}

}  // namespace carf::refer
