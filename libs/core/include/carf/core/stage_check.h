// `--check` for every stage executable (docs/pipeline.md): the stage parses
// its flags and computes its inputs' fingerprints exactly as in a run, then,
// at the point where a run would decide to skip or to work, reports that
// decision instead of acting on it. The report travels as an exception so
// that nothing after the decision point (staging, writing, training) can
// run; RunApp prints its line and exits 0 (up to date) or 3 (would run).
#pragma once

#include <exception>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "carf/core/workspace.h"

namespace carf {

inline constexpr int kExitWouldRun = 3;

class StageCheckOutcome : public std::exception {
 public:
  // why: "" when up to date, else the reason a run would work.
  StageCheckOutcome(std::string stage, std::string why);
  const char* what() const noexcept override { return line_.c_str(); }
  bool up_to_date() const { return why_.empty(); }
  const std::string& why() const { return why_; }
  int exit_code() const { return up_to_date() ? 0 : kExitWouldRun; }

 private:
  std::string stage_, why_, line_;
};

// With `check` set: throws the outcome (why = "" means up to date). Without, returns.
// `forced` (the stage's --force) always means "would run".
void ReportStageCheck(bool check, const std::string& stage, bool forced, const std::string& why);

// Workspace::WhyOutOfDate, or "output missing: <path>" when the record is
// current but the stage's main output is gone.
std::string OutOfDateOrMissing(const Workspace& ws, const std::string& stage, const nlohmann::json& inputs,
                               const nlohmann::json& flags, const std::filesystem::path& output);

// The decision every stage makes before it works, in one place: the reason
// it would run (OutOfDateOrMissing) is reported under `check` (nothing after
// this call runs), else true when the stage may skip: not `forced` (--force,
// --resume), its record current and its main `output` present.
bool StageUpToDate(const Workspace& ws, const std::string& stage, const nlohmann::json& inputs,
                   const nlohmann::json& flags, const std::filesystem::path& output, bool forced, bool check);

}  // namespace carf
