// Where the planned stages run (docs/cluster.md): on this machine, one after
// the other (local), or as a chain of batch jobs on a Slurm cluster. The
// plan is the same for every executor (each stage asked with --check); an
// executor only runs it. Another scheduler is one more implementation of
// this interface and one more name in MakeExecutor.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "carf/pipelines/pipeline.h"

namespace carf::pipelines {

// The outcome of one planned stage, for the summary.
struct StageOutcome {
  std::string name;
  std::string result;  // "ran", "skipped (up to date)", "submitted as job 12", "failed (exit 1)", ...
  double seconds = 0;
  std::string log;     // its log file, where the executor keeps one
};

struct ExecuteResult {
  int exit_code = 0;    // 0, or 2 when the failed stage refused its input, else 1
  std::string failure;  // one line, printed after the summary
};

class Executor {
 public:
  virtual ~Executor() = default;
  virtual std::string Name() const = 0;
  // Before planning: InputError (exit 2) when the executor cannot be used
  // here (e.g. sbatch not installed), or the workspace is busy with its jobs.
  virtual void CheckUsable(const PipelineOptions& options) = 0;
  // True after CheckUsable found work of an earlier run still going (a
  // queued chain) that this run follows instead of planning anew.
  virtual bool FollowsEarlierJobs() const { return false; }
  // Runs or submits the plan's kRun entries (or follows the earlier work,
  // with an empty plan); fills `outcomes` (one per stage).
  virtual ExecuteResult Execute(const std::vector<PlanEntry>& plan, const PipelineOptions& options,
                                std::vector<StageOutcome>* outcomes) = 0;
};

// "local" or "slurm"; InputError naming the choices for anything else.
std::unique_ptr<Executor> MakeExecutor(const std::string& name);
std::unique_ptr<Executor> MakeLocalExecutor();
std::unique_ptr<Executor> MakeSlurmExecutor();

// Whether a stage trains (and so is given a GPU by a cluster executor).
bool IsTrainingStage(const std::string& name);

// Both trainings resume an interrupted run from their checkpoint.
std::string CheckpointOf(const std::string& name);  // "" for other stages: relative to the workspace

}  // namespace carf::pipelines
