#include "carf/core/log.h"

#include <spdlog/sinks/stdout_color_sinks.h>

namespace carf::log {

void Init(Verbosity verbosity) {
  auto logger = spdlog::stderr_color_mt("carf");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");
  switch (verbosity) {
    case Verbosity::kQuiet: spdlog::set_level(spdlog::level::warn); break;
    case Verbosity::kNormal: spdlog::set_level(spdlog::level::info); break;
    case Verbosity::kVerbose: spdlog::set_level(spdlog::level::debug); break;
  }
}

}  // namespace carf::log
