#include "carf/pipelines/pipeline.h"

#include <algorithm>
#include <map>

#include <fmt/format.h>

#include "carf/core/error.h"
#include "carf/core/stage_check.h"
#include "carf/pipelines/process.h"

namespace carf::pipelines {

namespace {

size_t IndexOf(const std::string& name, const std::string& flag) {
  const auto& names = StageNames();
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) ThrowInput("{} {}: no such stage (stages: {})", flag, name, StageNameList());
  return static_cast<size_t>(it - names.begin());
}

// The last non-empty line of a child's output (its one-line error).
std::string LastLine(const std::string& s) {
  size_t end = s.find_last_not_of("\n ");
  if (end == std::string::npos) return "";
  const size_t begin = s.find_last_of('\n', end);
  return s.substr(begin == std::string::npos ? 0 : begin + 1, end - (begin == std::string::npos ? 0 : begin + 1) + 1);
}

const char* ActionName(PlanAction a) {
  switch (a) {
    case PlanAction::kRun: return "run";
    case PlanAction::kSkip: return "skip";
    case PlanAction::kBlocked: return "blocked";
    case PlanAction::kOutside: return "not asked";
  }
  return "?";
}

}  // namespace

std::vector<PlanEntry> PlanPipeline(const std::vector<StageNode>& graph, const PipelineOptions& o) {
  const size_t from = o.from.empty() ? 0 : IndexOf(o.from, "--from");
  const size_t to = o.to.empty() ? StageNames().size() - 1 : IndexOf(o.to, "--to");
  if (from > to) ThrowInput("--from {} comes after --to {}", o.from, o.to);
  std::map<std::string, const PlanEntry*> by_name;
  std::vector<PlanEntry> plan;
  plan.reserve(graph.size());
  for (const StageNode& node : graph) {
    PlanEntry e{node, PlanAction::kRun, ""};
    const size_t index = IndexOf(node.name, "stage");
    const bool needs_masks = node.name == "import_masks" || node.name == "train" || node.name == "render" || node.name == "eval";
    const PlanEntry* running = nullptr;
    const PlanEntry* blocked = nullptr;
    for (const std::string& up : node.upstream) {
      const auto it = by_name.find(up);
      if (it == by_name.end()) continue;
      if (it->second->action == PlanAction::kRun && !running) running = it->second;
      if (it->second->action == PlanAction::kBlocked && !blocked) blocked = it->second;
    }
    if (index < from) {
      e = {node, PlanAction::kOutside, "before --from " + o.from};
    } else if (index > to) {
      e = {node, PlanAction::kOutside, "after --to " + o.to};
    } else if (needs_masks && o.masks_dir.empty()) {
      e = {node, PlanAction::kBlocked, "no pseudo masks: give --masks DIR or put masks/ beside IMAGES_DIR"};
    } else if (blocked) {
      e = {node, PlanAction::kBlocked, "needs " + blocked->node.name};
    } else if (running) {
      e = {node, PlanAction::kRun, "after " + running->node.name};
    } else {
      std::vector<std::string> args = node.args;
      args.push_back("--check");
      const ProcessResult r = RunProcess(o.bin_dir / node.executable, args, true);
      if (r.exit_code == 0) {
        e = {node, PlanAction::kSkip, "up to date"};
      } else if (r.exit_code == kExitWouldRun) {
        std::string why = LastLine(r.output);
        const size_t at = why.find(": would run: ");
        if (at != std::string::npos) why = why.substr(at + 13);
        // Rerunning SfM over a workspace made from other photos would replace
        // everything in it: the user must say so.
        if (node.name == "sfm" && why.rfind("input changed: images", 0) == 0) {
          ThrowInput("{} was made from other images than {}; give another --workspace, or --force sfm to rebuild it",
                     o.workspace.string(), o.images_dir.string());
        }
        e = {node, PlanAction::kRun, why};
      } else {
        ThrowInput("{}: {}", node.name, LastLine(r.output));
      }
    }
    plan.push_back(e);
    by_name[node.name] = &plan.back();
  }
  return plan;
}

std::string FormatPlan(const std::vector<PlanEntry>& plan) {
  std::string out = fmt::format("{:<14} {:<10} {}\n", "stage", "plan", "why");
  for (const PlanEntry& e : plan) out += fmt::format("{:<14} {:<10} {}\n", e.node.name, ActionName(e.action), e.why);
  return out;
}

}  // namespace carf::pipelines
