// carf_eval as a function: scores the workspace's field against ground truth
// and/or aligns its reconstruction to reference poses, then writes
// summary.json, per_query.csv, per_view.csv, poses.csv and report.html
// (docs/eval.md). Every input is checked before anything is written; the
// output folder is swapped in whole at the end.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/eval/pose_alignment.h"
#include "carf/refer/query_views.h"

namespace carf::eval {

struct EvalOptions {
  std::filesystem::path workspace;
  std::filesystem::path ground_truth;     // empty: no mask scores
  std::filesystem::path reference_poses;  // empty: no pose accuracy
  std::filesystem::path out_dir;          // empty: WS/eval (recorded in workspace.json as stage "eval")
  std::filesystem::path text_model_dir;   // empty: the default
  std::filesystem::path queries_file;     // --queries: unseen phrasings to score (unseen_queries.h)
  std::string unseen_text = "object";     // how they are answered: object or field (refer/field_predictor.h)
  refer::ViewChoice views = refer::ViewChoice::kTest;
  double top_k = 0.05;
  int max_pairs = 16;
  double margin_3d = 0.01;  // a Gaussian is its object's within this distance of the solid (truth units)
  PoseAlignmentOptions pose;
  bool force = false;  // evaluate even when WS/eval is up to date
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
};

struct EvalResult {
  nlohmann::json summary;
  std::filesystem::path out_dir;
  std::vector<std::string> warnings;
};

EvalResult RunEval(const EvalOptions& options);


}  // namespace carf::eval
