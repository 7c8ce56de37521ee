#include "carf/core/stage_check.h"

#include <fmt/format.h>

namespace carf {

StageCheckOutcome::StageCheckOutcome(std::string stage, std::string why)
    : stage_(std::move(stage)), why_(std::move(why)) {
  line_ = why_.empty() ? fmt::format("{}: up to date", stage_) : fmt::format("{}: would run: {}", stage_, why_);
}

void ReportStageCheck(bool check, const std::string& stage, bool forced, const std::string& why) {
  if (!check) return;
  throw StageCheckOutcome(stage, forced ? "forced (--force)" : why);
}

std::string OutOfDateOrMissing(const Workspace& ws, const std::string& stage, const nlohmann::json& inputs,
                               const nlohmann::json& flags, const std::filesystem::path& output) {
  std::string why = ws.WhyOutOfDate(stage, inputs, flags);
  if (why.empty() && !std::filesystem::exists(output)) {
    why = "output missing: " + output.lexically_relative(ws.root()).string();
  }
  return why;
}

bool StageUpToDate(const Workspace& ws, const std::string& stage, const nlohmann::json& inputs,
                   const nlohmann::json& flags, const std::filesystem::path& output, bool forced, bool check) {
  const std::string why = OutOfDateOrMissing(ws, stage, inputs, flags, output);
  ReportStageCheck(check, stage, forced, why);
  return !forced && why.empty();
}

}  // namespace carf
