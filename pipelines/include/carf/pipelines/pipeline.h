// carf_pipeline as functions: the plan (each stage asked with --check) and
// the run (each planned stage as its own executable), docs/pipeline.md.
#pragma once

#include <string>
#include <vector>

#include "carf/pipelines/stage_graph.h"

namespace carf::pipelines {

enum class PlanAction { kRun, kSkip, kBlocked, kOutside };

struct PlanEntry {
  StageNode node;
  PlanAction action = PlanAction::kRun;
  std::string why;  // "up to date", "flags changed: ...", "after sfm", "before --from train", ...
};

// Asks every stage whose upstream is settled; a stage after one that runs
// runs too (its inputs change). InputError with the stage's own message when
// its --check fails on bad input.
std::vector<PlanEntry> PlanPipeline(const std::vector<StageNode>& graph, const PipelineOptions& options);

std::string FormatPlan(const std::vector<PlanEntry>& plan);

// Plans, prints the plan, runs it (unless dry_run), prints the summary.
// Returns the exit code: 0, or the failed stage's.
int RunPipeline(const PipelineOptions& options);

}  // namespace carf::pipelines
