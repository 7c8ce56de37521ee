#include "carf/core/stage.h"

#include <utility>

namespace carf {

StageRun::StageRun(Workspace& ws, std::string stage, std::chrono::steady_clock::time_point start)
    : ws_(ws), stage_(std::move(stage)), start_(start) {}

double StageRun::Seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

bool StageRun::UpToDate(const nlohmann::json& inputs, const nlohmann::json& flags,
                        const std::filesystem::path& output, bool forced, bool check) const {
  return StageUpToDate(ws_, stage_, inputs, flags, output, forced, check);
}

const Workspace::Staging& StageRun::Staging() {
  if (!staging_) staging_.emplace(ws_.MakeStaging(stage_));
  return *staging_;
}

double StageRun::Commit(const std::vector<std::filesystem::path>& outputs, const nlohmann::json& flags,
                        const nlohmann::json& inputs, const nlohmann::json& results) {
  StageRecord record;
  record.status = StageStatus::kDone;
  record.flags = flags;
  record.inputs = inputs;
  record.results = results;
  record.seconds = Seconds();
  ws_.CommitStage(Staging(), outputs, stage_, record);
  return record.seconds;
}

}  // namespace carf
