#include "carf/core/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>

#include <fmt/format.h>

#include "carf/core/log.h"

namespace carf {

bool StdoutIsTerminal() { return ::isatty(STDOUT_FILENO) == 1; }

std::string PipelinePrefix() {
  const char* stage = std::getenv(kPipelineStageEnv);
  const char* start = std::getenv(kPipelineStartEnv);
  if (!stage || !*stage) return "";
  std::string prefix = fmt::format("[{}", stage);
  if (start && *start) {
    const double t0 = std::atof(start);
    const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    if (t0 > 0 && now >= t0) prefix += " " + FormatDuration(now - t0);
  }
  return prefix + "] ";
}

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const auto total = static_cast<long long>(seconds + 0.5);
  const long long h = total / 3600, m = (total / 60) % 60, s = total % 60;
  if (h > 0) return fmt::format("{}:{:02d}:{:02d}", h, m, s);
  return fmt::format("{}:{:02d}", m, s);
}

std::string FormatProgressLine(const ProgressSnapshot& s, int bar_width) {
  std::string line = s.label;
  const double rate = s.elapsed_s > 0 ? static_cast<double>(s.done) / s.elapsed_s : 0.0;
  if (s.total > 0) {
    const double frac = std::min(1.0, std::max(0.0, static_cast<double>(s.done) / s.total));
    const int filled = static_cast<int>(frac * bar_width);
    line += fmt::format(" {:3d}% [{}{}] {}/{}", static_cast<int>(frac * 100.0),
                        std::string(filled, '#'), std::string(bar_width - filled, ' '), s.done,
                        s.total);
  } else {
    line += fmt::format(" {}", s.done);
  }
  if (rate >= 10.0) {
    line += fmt::format(" {:.0f} it/s", rate);
  } else if (rate > 0.0) {
    line += fmt::format(" {:.2f} it/s", rate);
  }
  if (s.total > 0 && rate > 0.0) {
    const double remaining = static_cast<double>(std::max<int64_t>(0, s.total - s.done)) / rate;
    line += " ETA " + FormatDuration(remaining);
  } else {
    line += " " + FormatDuration(s.elapsed_s);
  }
  if (!s.status.empty()) line += "  " + s.status;
  return line;
}

ProgressBar::ProgressBar(std::string label, int64_t total)
    : ProgressBar(std::move(label), total, StdoutIsTerminal()) {}

ProgressBar::ProgressBar(std::string label, int64_t total, bool draw) : draw_(draw) {
  state_.label = std::move(label);
  state_.total = total;
  start_ = std::chrono::steady_clock::now();
  last_draw_ = start_ - std::chrono::seconds(1);
}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Advance(int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_.done += n;
  MaybeDrawLocked(false);
}

void ProgressBar::Set(int64_t done) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_.done = done;
  MaybeDrawLocked(false);
}

void ProgressBar::SetTotal(int64_t total) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_.total = total;
  MaybeDrawLocked(false);
}

void ProgressBar::SetStatus(std::string status) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_.status = std::move(status);
  MaybeDrawLocked(false);
}

ProgressSnapshot ProgressBar::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  ProgressSnapshot s = state_;
  s.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return s;
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (draw_) {
    MaybeDrawLocked(true);
    std::fputs("\n", stdout);
    std::fflush(stdout);
  } else {
    ProgressSnapshot s = state_;
    s.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    log::Debug("{}", FormatProgressLine(s, 0));
  }
}

void ProgressBar::MaybeDrawLocked(bool force) {
  if (!draw_ || (finished_ && !force)) return;
  const auto now = std::chrono::steady_clock::now();
  // Redraw at most 10 times per second: drawing must not cost more than the loop.
  if (!force && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  ProgressSnapshot s = state_;
  s.elapsed_s = std::chrono::duration<double>(now - start_).count();
  std::fprintf(stdout, "\r\033[K%s%s", PipelinePrefix().c_str(), FormatProgressLine(s).c_str());
  std::fflush(stdout);
}

}  // namespace carf
