// carf_batch as functions (docs/cluster.md): many scenes, each one
// carf_pipeline run, on this machine as a bounded queue or as one Slurm job
// chain per scene; at the end one table of every scene's stages and test
// mIoU, also written as JSON.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "carf/pipelines/stage_graph.h"

namespace carf::pipelines {

// One row of the scenes table:
//   images<TAB>queries<TAB>workspace[<TAB>masks[<TAB>ground_truth[<TAB>test_views]]]
// with "-" (or nothing) for an optional column left out; relative paths are
// relative to the table's folder. The scene's name is its workspace's.
struct SceneRow {
  int line = 0;
  std::string name;
  fs::path images, queries, workspace, masks, ground_truth, test_views;
};

// InputError naming the table and the line of the first bad row: too few or
// too many columns, a missing folder or file, two rows with one workspace
// (or one workspace name: logs are kept by name), and what carf_pipeline
// would refuse before its first stage (a malformed queries file, ...).
std::vector<SceneRow> ReadScenesTable(const fs::path& table);

struct BatchOptions {
  fs::path table;
  PipelineOptions pipeline;  // executor, preset, stage args, cluster options: the same for every scene
  int max_parallel = 1;      // local: pipelines at once (a Slurm batch runs every scene's at once)
  fs::path json;             // the summary; empty: <table stem>_summary.json beside the table
  fs::path logs;             // one log per scene; empty: <table stem>_logs/ beside the table
};

struct SceneResult {
  SceneRow row;
  int exit_code = -1;
  double seconds = 0;
  fs::path log;
  std::vector<std::pair<std::string, std::string>> stages;  // record name -> done | failed | queued | running | -
  std::optional<double> test_miou;                          // with ground truth, once eval is done
};

// Reads a scene's state from its workspace (records, queued jobs, eval summary).
SceneResult DescribeScene(const SceneRow& row);

std::string FormatBatchTable(const std::vector<SceneResult>& results);

// Runs every scene; prints a line as each ends, then the table; writes the
// JSON. 0 when every scene's pipeline exited 0, else 1.
int RunBatch(const BatchOptions& options);

}  // namespace carf::pipelines
