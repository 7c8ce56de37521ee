// The local executor: every planned stage as a child process of this one,
// in plan order, its output passed through (docs/pipeline.md, "Plan, then run").
#include <chrono>
#include <cstdlib>
#include <iostream>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/progress.h"
#include "carf/core/workspace_layout.h"
#include "carf/pipelines/executor.h"
#include "carf/pipelines/process.h"

namespace carf::pipelines {

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Both trainings resume an interrupted run from its checkpoint; a checkpoint
// the stage refuses (other flags or inputs) means a fresh run.
ProcessResult RunStage(const PlanEntry& e, const PipelineOptions& o) {
  const std::string checkpoint = CheckpointOf(e.node.name);
  if (!checkpoint.empty() && fs::is_regular_file(o.workspace / checkpoint) && e.why != "forced (--force)") {
    std::vector<std::string> args = e.node.args;
    args.push_back("--resume");
    const ProcessResult r = RunProcess(o.bin_dir / e.node.executable, args, false);  // live progress
    if (r.exit_code != 2) return r;
    std::cout << "pipeline: the checkpoint does not match this training (see above); training afresh\n";
  }
  return RunProcess(o.bin_dir / e.node.executable, e.node.args, false);
}

class LocalExecutor final : public Executor {
 public:
  std::string Name() const override { return "local"; }
  void CheckUsable(const PipelineOptions&) override {}

  ExecuteResult Execute(const std::vector<PlanEntry>& plan, const PipelineOptions& o, std::vector<StageOutcome>* outcomes) override {
    const auto t0 = std::chrono::steady_clock::now();
    size_t total = 0, done = 0;
    for (const PlanEntry& e : plan) total += e.action == PlanAction::kRun;
    for (const PlanEntry& e : plan) {
      if (e.action != PlanAction::kRun) {
        outcomes->push_back({e.node.name, e.action == PlanAction::kSkip ? "skipped (up to date)" : e.why, 0, ""});
        continue;
      }
      ++done;
      std::cout << fmt::format("== [{}/{}] {}: {}; {} into the pipeline\n", done, total, e.node.name, e.why,
                               FormatDuration(Seconds(t0)))
                << std::flush;
      ::setenv(kPipelineStageEnv, fmt::format("{}/{} {}", done, total, e.node.name).c_str(), 1);
      const auto stage_t0 = std::chrono::steady_clock::now();
      const ProcessResult r = RunStage(e, o);
      ::unsetenv(kPipelineStageEnv);
      if (r.exit_code != 0) {
        outcomes->push_back({e.node.name, fmt::format("failed (exit {})", r.exit_code), Seconds(stage_t0), ""});
        return {r.exit_code == 2 ? 2 : 1,
                fmt::format("stage {} failed (exit {}); the stages before it are kept, rerun to continue", e.node.name, r.exit_code)};
      }
      outcomes->push_back({e.node.name, "ran", Seconds(stage_t0), ""});
    }
    return {};
  }
};

}  // namespace

std::unique_ptr<Executor> MakeLocalExecutor() { return std::make_unique<LocalExecutor>(); }

std::unique_ptr<Executor> MakeExecutor(const std::string& name) {
  if (name == "local") return MakeLocalExecutor();
  if (name == "slurm") return MakeSlurmExecutor();
  ThrowInput("--executor {}: unknown (executors: local, slurm)", name);
}

bool IsTrainingStage(const std::string& name) { return name == "pretrain" || name == "train"; }

std::string CheckpointOf(const std::string& name) {
  if (name == "train") return layout::kFieldCheckpoint;
  if (name == "pretrain") return layout::kPretrainCheckpoint;
  return "";
}

}  // namespace carf::pipelines
