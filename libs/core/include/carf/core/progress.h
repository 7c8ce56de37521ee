// A progress bar for long loops: percent, count, rate, ETA and a free-form
// status ("loss 0.12"). It draws on stdout only when stdout is a terminal;
// otherwise it stays quiet and Finish() logs one summary line to stderr.
// Thread-safe: Advance() may be called from pool workers.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace carf {

struct ProgressSnapshot {
  std::string label;
  int64_t done = 0;
  int64_t total = 0;  // <= 0: unknown total (no percent, no ETA)
  double elapsed_s = 0.0;
  std::string status;
};

// Formats one line, e.g. "features  45% [#####     ] 5/11 2.3 it/s ETA 0:03  status".
// Pure function so the format is testable.
std::string FormatProgressLine(const ProgressSnapshot& s, int bar_width = 24);

// "1:02:03" / "2:03" style duration.
std::string FormatDuration(double seconds);

class ProgressBar {
 public:
  // total <= 0 means unknown. `enabled` overrides TTY detection when set.
  ProgressBar(std::string label, int64_t total);
  ProgressBar(std::string label, int64_t total, bool draw);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Advance(int64_t n = 1);
  void Set(int64_t done);
  void SetTotal(int64_t total);
  void SetStatus(std::string status);
  // Draws the final state and ends the line (idempotent).
  void Finish();

  ProgressSnapshot Snapshot() const;
  bool draws() const { return draw_; }

 private:
  void MaybeDrawLocked(bool force);

  mutable std::mutex mutex_;
  ProgressSnapshot state_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  bool draw_ = false;
  bool finished_ = false;
};

// True when stdout is an interactive terminal.
bool StdoutIsTerminal();

// One display across a pipeline's stages: carf_pipeline sets these for each
// stage it runs, and every bar a stage draws starts with the pipeline's place,
// "[4/7 train 5:12] " (stage 4 of 7, 5:12 since the pipeline started).
inline constexpr const char* kPipelineStageEnv = "CARF_PIPELINE_STAGE";        // "4/7 train"
inline constexpr const char* kPipelineStartEnv = "CARF_PIPELINE_START_UNIX";   // seconds since the epoch
// "" outside a pipeline.
std::string PipelinePrefix();

}  // namespace carf
