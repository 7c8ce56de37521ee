// Runs one stage executable as a child process (no shell: arguments are
// passed as they are). With `capture`, stdout and stderr are collected and
// returned; without, the child writes to this process's terminal.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace carf::pipelines {

struct ProcessResult {
  int exit_code = -1;  // 128 + signal when killed
  std::string output;  // with capture: stdout and stderr merged
};

// InternalError when the process cannot be started.
ProcessResult RunProcess(const std::filesystem::path& executable, const std::vector<std::string>& args, bool capture);

}  // namespace carf::pipelines
