// The `pairs` stage of a workspace (carf_mine_pairs): reads the COLMAP model,
// mines view pairs and writes ws/pairs/{pairs.tsv, unpaired.tsv}.
//
// Source, first that exists:
//   1. options.model_dir when given (must be a sparse model folder)
//   2. ws/colmap/undistorted/sparse   (the model training uses; same ids and names)
//   3. ws/colmap/sparse/0
//   4. ws/colmap/database.db          (two-view inlier counts)
// A model without 3D points falls back to database.db when it exists, and is
// refused (InputError) otherwise.
//
// Outputs are built in a staging folder and swapped in on success; the stage
// record "pairs" in workspace.json holds the input fingerprint, the flags and
// the counts. A run whose inputs and flags match the last successful run is
// skipped unless options.force.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/pairs/pair_mining.h"

namespace carf::pairs {

inline constexpr const char* kPairsStageName = "pairs";
inline constexpr const char* kDepthMetricUnavailable =
    "depth metric needs pretrained gaussians and the rasterizer (not available yet)";

struct MinePairsStageOptions {
  std::filesystem::path workspace;
  PairMiningOptions mining;
  std::filesystem::path model_dir;  // empty: choose as above
  bool force = false;               // run even when up to date
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
};

struct MinePairsStageResult {
  bool skipped_up_to_date = false;
  CovisibilitySource source = CovisibilitySource::kSparseModel;
  std::filesystem::path source_path;
  std::filesystem::path pairs_path;     // ws/pairs/pairs.tsv
  std::filesystem::path unpaired_path;  // ws/pairs/unpaired.tsv
  size_t num_views = 0;
  size_t num_points = 0;          // 3D points (sparse model) or 0
  size_t num_covisible_pairs = 0;
  size_t num_candidate_pairs = 0;
  size_t num_pairs = 0;
  // Views without a partner, with image names.
  struct Unpaired {
    std::string name;
    UnpairedReason reason;
    double best_score;
  };
  std::vector<Unpaired> unpaired;
  std::vector<std::string> warnings;  // also logged
  double seconds = 0.0;
};

// Throws InputError for bad options (incl. the depth metric), a missing or
// unusable source, or a workspace that cannot be opened; Error on I/O failure.
MinePairsStageResult RunMinePairsStage(const MinePairsStageOptions& options);

// The human summary the app prints (several lines, ends with a newline).
std::string FormatMinePairsSummary(const MinePairsStageResult& result, const PairMiningOptions& mining);

}  // namespace carf::pairs
