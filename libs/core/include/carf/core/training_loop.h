// The resumable loop both training stages share (carf_pretrain, carf_train):
// the log rows that travel with the checkpoint, the stop flag checked before
// every step (Ctrl-C: a checkpoint, then out), and a checkpoint every N
// steps. What a step is, and what a failed step keeps, stays the stage's.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

namespace carf {

// log.csv's rows as kept beside a checkpoint (`header` not included), and
// the last value of their last column: the seconds of the runs so far.
struct TrainingLog {
  std::string rows;
  double seconds_offset = 0;
};
// The log a --resume continues (empty when the file is missing).
TrainingLog ResumeTrainingLog(const std::filesystem::path& checkpoint_log, const std::string& header);

struct LoopControl {
  int64_t steps = 0;             // the run's last step
  int64_t checkpoint_every = 0;  // 0: only when stopped (and by the stage at the end)
  const std::atomic<bool>* stop_requested = nullptr;
};

// Calls step() while current_step() < steps. Before each, a set stop flag
// saves a checkpoint and returns false (interrupted); after each, every
// checkpoint_every-th step short of the last saves one. True when done.
bool RunTrainingLoop(const LoopControl& control, const std::function<int64_t()>& current_step,
                     const std::function<void()>& step, const std::function<void()>& save_checkpoint);

}  // namespace carf
