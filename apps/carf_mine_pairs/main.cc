// carf_mine_pairs: overlap-aware view pairs from COLMAP covisibility
// (docs/pairs.md). Writes WS/pairs/pairs.tsv and WS/pairs/unpaired.tsv.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "carf/core/app.h"
#include "carf/pairs/mine_pairs_stage.h"

namespace {

int RunMinePairs(int argc, char** argv) {
  CLI::App app{"Mine training view pairs that see the same scene content, from the COLMAP model's "
               "covisibility (shared 3D points), or from database.db two-view inliers as a fallback."};
  carf::CommonFlags common;
  carf::pairs::MinePairsStageOptions options;
  std::string workspace;
  std::string metric = "min";
  std::string model;
  app.add_option("-w,--workspace", workspace, "Workspace folder")->required();
  app.add_option("--min-overlap", options.mining.min_overlap,
                 "Keep pairs whose overlap score is at least this, in (0, 1]")
      ->capture_default_str();
  app.add_option("--max-partners", options.mining.max_partners,
                 "At most this many partners per view (0 = no limit)")
      ->capture_default_str();
  app.add_option("--metric", metric,
                 "Overlap score: min (shared / min(|P_a|, |P_b|)), jaccard (shared / union), or depth "
                 "(needs pretrained Gaussians; not available yet)")
      ->capture_default_str();
  app.add_option("--model", model,
                 "Sparse model folder to use instead of WS/colmap/undistorted/sparse or WS/colmap/sparse/0");
  app.add_flag("--force", options.force, "Recompute even when the pairs are up to date");
  app.add_flag("--check", options.check, "Print whether the stage is up to date (exit 0) or would run and why (exit 3); change nothing");
  common.Add(app);
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  common.Apply();

  options.workspace = workspace;
  options.model_dir = model;
  options.mining.metric = carf::pairs::ParseOverlapMetric(metric);
  const carf::pairs::MinePairsStageResult result = carf::pairs::RunMinePairsStage(options);
  std::cout << carf::pairs::FormatMinePairsSummary(result, options.mining) << std::flush;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_mine_pairs", [&] { return RunMinePairs(argc, argv); });
}
