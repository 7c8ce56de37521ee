// The workspace stage "train" (carf_train): the CaRF referring field over the
// pretrained Gaussians (docs/refer.md). Reads gaussians/, queries.json,
// masks/, pairs/ and the text model; writes (swapped in as one folder)
//   field/field.safetensors, field/config.json   the field (field_io.h)
//   field/log.csv                                step, losses, tau, grad norm, steps/s, seconds
//   field/checkpoint/state.bin                   for --resume
// While training, the checkpoint (and the log so far) are replaced in
// ws/field/checkpoint/ every checkpoint_every steps and on interruption.
// With --method lift the same inputs give field/ holding the lifted votes
// instead (lift.h): no training, no checkpoint; carf_query and carf_eval use
// it like a field. Bad input is InputError before anything is written; a non-finite loss is an
// Error naming the step and the loss, and the last good state is kept as the
// checkpoint.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "carf/refer/field_config.h"
#include "carf/refer/train_options.h"
#include "carf/refer/trainer.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

namespace fs = std::filesystem;

inline constexpr const char* kTrainStageName = "train";

// What carf_train makes: the trained field, or the training-free lift of the
// pseudo masks onto the Gaussians (lift.h; --method lift).
enum class TrainMethod { kField, kLift };

struct TrainStageOptions {
  fs::path workspace;
  TrainMethod method = TrainMethod::kField;
  FieldConfig model;           // text_hidden is taken from the text model
  TrainOptions train;
  fs::path test_views_file;    // --test-views (empty: the recorded split, else every 8th)
  fs::path text_model_dir;     // empty: the default model (text/model_location.h)
  fs::path hold_out_file;      // --hold-out-queries: query ids (first column) not to train on
  bool resume = false;
  bool force = false;
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
  double cache_mb = -1;        // weight-cache budget; < 0: a quarter of physical memory
  int64_t checkpoint_every = 500;
  int64_t log_every = 10;
  splat::RasterDevice device = splat::RasterDevice::kCpu;
  const std::atomic<bool>* stop_requested = nullptr;
  std::function<void(const StepReport&, double)> on_step;  // after every step, with this run's seconds
};

struct TrainStageResult {
  TrainMethod method = TrainMethod::kField;
  bool skipped_up_to_date = false;
  bool interrupted = false;
  int64_t start_step = 0, final_step = 0;
  size_t num_gaussians = 0, num_train_views = 0, num_test_views = 0, num_queries = 0, num_trained_queries = 0;
  size_t num_masks = 0, num_pairs = 0;
  size_t cached_views = 0, rasterised_views = 0, cache_bytes = 0;
  std::vector<std::string> skipped_queries, unpaired_queries;
  double seconds = 0, steps_per_second = 0;
  double final_loss = 0;  // mean total loss over the last 100 steps of this run
  int64_t clipped_steps = 0;  // this run's steps whose gradient norm was clipped
  StepProfile profile;    // seconds per module, summed over this run's steps
  fs::path field_dir, checkpoint_path;
  std::vector<std::string> unsupported_queries;  // --method lift: no Gaussian visible in their masked views
};

TrainStageResult RunTrainStage(const TrainStageOptions& options);
std::string FormatTrainSummary(const TrainStageResult& result);

// The weight-cache budget in bytes for --cache-mb (< 0: a quarter of physical memory).
size_t CacheBudgetBytes(double cache_mb);

}  // namespace carf::refer
