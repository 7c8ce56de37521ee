// The frame every stage runs in (docs/workspace.md, "Rules every stage follows"): one StageRun
// per run of a stage in a workspace, and RecordingFailure around its work.
//
//   StageRun run(ws, "pairs");
//   if (run.UpToDate(inputs, flags, ws.Path(layout::kPairsTsv), force, check)) return ...;  // or --check's report
//   ... write under run.Staged(layout::kPairsDir) ...
//   run.Commit({layout::kPairsDir}, flags, inputs, results);  // outputs and record swap in together
//
// A failed run leaves the previous outputs and record as they were (the
// staging folder goes with the StageRun); RecordingFailure adds the failure
// to the stage's record. Bad input (InputError) is not recorded: the user's
// next command is a fixed one, and the workspace stays as it was.
#pragma once

#include <chrono>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/stage_check.h"
#include "carf/core/workspace.h"

namespace carf {

class StageRun {
 public:
  // `start`: when the run began, if before the workspace was opened (a
  // stage that counts its loading in its seconds).
  StageRun(Workspace& ws, std::string stage,
           std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now());

  const std::string& stage() const { return stage_; }
  // Seconds since the run began (the record's "seconds").
  double Seconds() const;

  // StageUpToDate for this stage: true when the run may skip; under `check`
  // the decision is reported instead (nothing after this call runs).
  bool UpToDate(const nlohmann::json& inputs, const nlohmann::json& flags, const std::filesystem::path& output,
                bool forced, bool check) const;

  // The run's staging folder inside the workspace, made on first use.
  const Workspace::Staging& Staging();
  std::filesystem::path Staged(const std::filesystem::path& relative) { return Staging().Path(relative); }

  // Moves the staged `outputs` (paths relative to the workspace) in and
  // records the stage done with these flags, inputs and results, as one
  // transaction (Workspace::CommitStage). Returns the run's seconds as recorded.
  double Commit(const std::vector<std::filesystem::path>& outputs, const nlohmann::json& flags,
                const nlohmann::json& inputs, const nlohmann::json& results);

 private:
  Workspace& ws_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
  std::optional<Workspace::Staging> staging_;
};

// Runs body() and returns what it returns. A failure other than bad input
// (InputError) or a --check report is recorded as `stage`'s last failure
// (not in a workspace opened read-only, as under --check), then propagates
// unchanged.
template <typename Fn>
auto RecordingFailure(Workspace& ws, const std::string& stage, Fn&& body) -> decltype(body()) {
  try {
    return body();
  } catch (const StageCheckOutcome&) {
    throw;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    if (ws.writable()) ws.RecordFailure(stage, e.what());
    throw;
  }
}

}  // namespace carf
