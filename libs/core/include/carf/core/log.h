// Logging: a thin layer over spdlog that writes to stderr, so stdout stays
// free for results and the progress bar. Libraries log through carf::log.
#pragma once

#include <spdlog/spdlog.h>

namespace carf::log {

enum class Verbosity { kQuiet, kNormal, kVerbose };

// Configures the process-wide logger (apps call this once).
void Init(Verbosity verbosity);

template <typename... Args>
void Debug(spdlog::format_string_t<Args...> f, Args&&... a) { spdlog::debug(f, std::forward<Args>(a)...); }
template <typename... Args>
void Info(spdlog::format_string_t<Args...> f, Args&&... a) { spdlog::info(f, std::forward<Args>(a)...); }
template <typename... Args>
void Warn(spdlog::format_string_t<Args...> f, Args&&... a) { spdlog::warn(f, std::forward<Args>(a)...); }
template <typename... Args>
void Error(spdlog::format_string_t<Args...> f, Args&&... a) { spdlog::error(f, std::forward<Args>(a)...); }

}  // namespace carf::log
