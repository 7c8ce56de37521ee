#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/progress.h"
#include "carf/core/workspace_layout.h"
#include "carf/pipelines/executor.h"
#include "carf/pipelines/pipeline.h"
#include "carf/pipelines/process.h"

namespace carf::pipelines {

namespace {

void PrintSummary(std::vector<StageOutcome> outcomes, double wall, const PipelineOptions& o, bool blocked) {
  // In plan order, whatever order the executor learnt the outcomes in.
  const auto rank = [](const StageOutcome& r) {
    const auto& names = StageNames();
    return std::find(names.begin(), names.end(), r.name) - names.begin();
  };
  std::stable_sort(outcomes.begin(), outcomes.end(), [&](const auto& a, const auto& b) { return rank(a) < rank(b); });
  std::cout << fmt::format("\n{:<14} {:>9}  {}\n", "stage", "seconds", "result");
  for (const StageOutcome& r : outcomes) {
    std::cout << fmt::format("{:<14} {:>9.1f}  {}{}\n", r.name, r.seconds, r.result, r.log.empty() ? "" : "  log: " + r.log);
  }
  std::cout << fmt::format("{:<14} {:>9.1f}\n", "total", wall);
  if (fs::is_regular_file(o.workspace / layout::kFieldConfig)) std::cout << "field:  " << (o.workspace / layout::kFieldDir).string() << "\n";
  if (fs::is_regular_file(o.workspace / layout::kRendersIndex)) std::cout << "renders: " << (o.workspace / layout::kRendersDir).string() << "\n";
  if (fs::is_regular_file(o.workspace / "eval/report.html")) std::cout << "report: " << (o.workspace / "eval/report.html").string() << "\n";
  if (fs::is_regular_file(o.workspace / layout::kFieldConfig)) {
    // The page that asks this workspace anything (docs/serve.md).
    std::cout << "ask it in a browser: " << (o.bin_dir / "carf_serve").string() << " --workspace '" << o.workspace.string()
              << "'  (then open http://127.0.0.1:8080/)\n";
  }
  if (blocked) {
    std::cout << "pipeline: stopped before the referring field: no pseudo masks; give --masks DIR (any layout "
                 "carf_import_masks takes) or put masks/<query_id>/<image>.png beside the images\n";
  }
}

}  // namespace

int RunPipeline(const PipelineOptions& given) {
  PipelineOptions o = ResolveDefaults(given);
  if (o.bin_dir.empty()) o.bin_dir = ExecutableDir();
  const std::unique_ptr<Executor> executor = MakeExecutor(o.executor);
  const std::vector<StageNode> graph = BuildStageGraph(o);
  for (const StageNode& n : graph) {
    if (!fs::is_regular_file(o.bin_dir / n.executable)) ThrowInput("{}: not found beside carf_pipeline ({})", n.executable, o.bin_dir.string());
  }
  executor->CheckUsable(o);
  std::vector<PlanEntry> plan;
  if (!executor->FollowsEarlierJobs()) {
    plan = PlanPipeline(graph, o);
    std::cout << "pipeline: workspace " << o.workspace.string() << "\n" << FormatPlan(plan) << std::flush;
    if (o.dry_run) return 0;
  }

  // Every stage's progress bar starts with the pipeline's place (core/progress.h).
  const double start_unix = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  ::setenv(kPipelineStartEnv, fmt::format("{:.3f}", start_unix).c_str(), 1);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<StageOutcome> outcomes;
  const ExecuteResult result = executor->Execute(plan, o, &outcomes);
  bool blocked = false;
  for (const PlanEntry& e : plan) blocked |= e.action == PlanAction::kBlocked;
  PrintSummary(outcomes, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), o,
               blocked && result.exit_code == 0);
  if (result.exit_code != 0) std::cerr << "carf_pipeline: error: " << result.failure << "\n";
  return result.exit_code;
}

}  // namespace carf::pipelines
