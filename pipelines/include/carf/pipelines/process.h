// Runs one stage executable as a child process (no shell: arguments are
// passed as they are). With `capture`, stdout and stderr are collected and
// returned; without, the child writes to this process's terminal.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace carf::pipelines {

struct ProcessResult {
  int exit_code = -1;  // 128 + signal when killed
  std::string output;  // with capture: stdout and stderr merged
};

// InternalError when the process cannot be started.
ProcessResult RunProcess(const std::filesystem::path& executable, const std::vector<std::string>& args, bool capture);

// Starts a child whose stdout and stderr go to `log` (created or truncated)
// and returns without waiting: its pid. The child dies with this process.
int StartProcess(const std::filesystem::path& executable, const std::vector<std::string>& args,
                 const std::filesystem::path& log);
// The folder of this program's executable (where the stage executables are
// installed beside it); empty when /proc cannot say.
std::filesystem::path ExecutableDir();

// Waits for any child of StartProcess to end: its pid and exit code (128 + signal when killed).
std::pair<int, int> WaitAnyProcess();

}  // namespace carf::pipelines
