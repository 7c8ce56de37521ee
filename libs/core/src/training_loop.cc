#include "carf/core/training_loop.h"

#include "carf/core/files.h"

namespace carf {

TrainingLog ResumeTrainingLog(const std::filesystem::path& checkpoint_log, const std::string& header) {
  TrainingLog log;
  if (!std::filesystem::is_regular_file(checkpoint_log)) return log;
  log.rows = ReadFile(checkpoint_log);
  if (log.rows.rfind(header, 0) == 0) log.rows.erase(0, header.size());
  log.seconds_offset = LastCsvNumber(log.rows);  // the seconds column counts training over all runs
  return log;
}

bool RunTrainingLoop(const LoopControl& control, const std::function<int64_t()>& current_step,
                     const std::function<void()>& step, const std::function<void()>& save_checkpoint) {
  while (current_step() < control.steps) {
    if (control.stop_requested && control.stop_requested->load()) {
      save_checkpoint();
      return false;
    }
    step();
    const int64_t s = current_step();
    if (control.checkpoint_every > 0 && s % control.checkpoint_every == 0 && s < control.steps) save_checkpoint();
  }
  return true;
}

}  // namespace carf
