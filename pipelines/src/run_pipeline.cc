#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/progress.h"
#include "carf/pipelines/pipeline.h"
#include "carf/pipelines/process.h"

namespace carf::pipelines {

namespace {

fs::path SelfDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : self.parent_path();
}

struct StageRun {
  std::string name, action;
  double seconds = 0;
};

// Both trainings resume an interrupted run from its checkpoint; a checkpoint
// the stage refuses (other flags or inputs) means a fresh run.
ProcessResult RunStage(const fs::path& bin, const PlanEntry& e, const PipelineOptions& o) {
  const fs::path checkpoint = o.workspace / (e.node.name == "train" ? "field" : "gaussians") / "checkpoint/state.bin";
  if ((e.node.name == "train" || e.node.name == "pretrain") && fs::is_regular_file(checkpoint) &&
      e.why != "forced (--force)") {
    std::vector<std::string> args = e.node.args;
    args.push_back("--resume");
    const ProcessResult r = RunProcess(bin / e.node.executable, args, false);  // live progress
    if (r.exit_code != 2) return r;
    std::cout << "pipeline: the checkpoint does not match this training (see above); training afresh\n";
  }
  return RunProcess(bin / e.node.executable, e.node.args, false);
}

}  // namespace

int RunPipeline(const PipelineOptions& given) {
  PipelineOptions o = ResolveDefaults(given);
  if (o.bin_dir.empty()) o.bin_dir = SelfDir();
  const std::vector<StageNode> graph = BuildStageGraph(o);
  for (const StageNode& n : graph) {
    if (!fs::is_regular_file(o.bin_dir / n.executable)) ThrowInput("{}: not found beside carf_pipeline ({})", n.executable, o.bin_dir.string());
  }
  const std::vector<PlanEntry> plan = PlanPipeline(graph, o);
  std::cout << "pipeline: workspace " << o.workspace.string() << "\n" << FormatPlan(plan) << std::flush;
  if (o.dry_run) return 0;

  // Every stage's progress bar starts with the pipeline's place (core/progress.h).
  const double start_unix = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  ::setenv(kPipelineStartEnv, fmt::format("{:.3f}", start_unix).c_str(), 1);
  const auto pipeline_t0 = std::chrono::steady_clock::now();
  size_t total = 0, done = 0;
  for (const PlanEntry& e : plan) total += e.action == PlanAction::kRun;
  std::vector<StageRun> runs;
  bool blocked = false;
  for (const PlanEntry& e : plan) {
    if (e.action == PlanAction::kBlocked) blocked = true;
    if (e.action != PlanAction::kRun) {
      runs.push_back({e.node.name, e.action == PlanAction::kSkip ? "skipped (up to date)" : e.why, 0});
      continue;
    }
    ++done;
    const double so_far = std::chrono::duration<double>(std::chrono::steady_clock::now() - pipeline_t0).count();
    std::cout << fmt::format("== [{}/{}] {}: {}; {} into the pipeline\n", done, total, e.node.name, e.why,
                             FormatDuration(so_far))
              << std::flush;
    ::setenv(kPipelineStageEnv, fmt::format("{}/{} {}", done, total, e.node.name).c_str(), 1);
    const auto t0 = std::chrono::steady_clock::now();
    const ProcessResult r = RunStage(o.bin_dir, e, o);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (r.exit_code != 0) {
      std::cerr << fmt::format("carf_pipeline: error: stage {} failed (exit {}); the stages before it are kept, rerun to "
                               "continue\n",
                               e.node.name, r.exit_code);
      return r.exit_code == 2 ? 2 : 1;
    }
    runs.push_back({e.node.name, "ran", secs});
  }
  ::unsetenv(kPipelineStageEnv);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - pipeline_t0).count();
  std::cout << fmt::format("\n{:<14} {:>9}  {}\n", "stage", "seconds", "result");
  for (const StageRun& r : runs) std::cout << fmt::format("{:<14} {:>9.1f}  {}\n", r.name, r.seconds, r.action);
  std::cout << fmt::format("{:<14} {:>9.1f}\n", "total", wall);
  if (fs::is_regular_file(o.workspace / "field/config.json")) std::cout << "field:  " << (o.workspace / "field").string() << "\n";
  if (fs::is_regular_file(o.workspace / "renders/index.csv")) std::cout << "renders: " << (o.workspace / "renders").string() << "\n";
  if (fs::is_regular_file(o.workspace / "eval/report.html")) std::cout << "report: " << (o.workspace / "eval/report.html").string() << "\n";
  if (blocked) {
    std::cout << "pipeline: stopped before the referring field: no pseudo masks; give --masks DIR (any layout "
                 "carf_import_masks takes) or put masks/<query_id>/<image>.png beside the images\n";
  }
  return 0;
}

}  // namespace carf::pipelines
