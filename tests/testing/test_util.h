// Helpers shared by the test executables (header-only).
//   TempDir        a fresh folder removed at scope exit
//   SharedDataDir  ../shared/data (or $CARF_SHARED_DATA); empty when absent
//   BinDir         the build's bin/ folder (executables under test)
//   RunCommand     runs a shell command, returns exit code and merged output
//   CheckLine      the line a stage run with --check reports (StageCheckOutcome)
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include "carf/core/stage_check.h"

namespace carf::testing {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    const char* base = std::getenv("TMPDIR");
    path_ = fs::path(base ? base : "/tmp") /
            ("carf_test_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }
  fs::path operator/(const fs::path& p) const { return path_ / p; }

 private:
  fs::path path_;
};

inline fs::path SharedDataDir() {
  for (const char* var : {"CARF_SHARED_DATA", "CARF_DEFAULT_SHARED_DATA"}) {
    if (const char* v = std::getenv(var); v && fs::is_directory(v)) return fs::path(v);
  }
  return {};
}

// A real photo set under shared/data/real/<name>, or empty when absent.
inline fs::path RealDataDir(const std::string& name) {
  const fs::path root = SharedDataDir();
  if (root.empty()) return {};
  const fs::path dir = root / "real" / name;
  return fs::is_directory(dir) ? dir : fs::path();
}

inline fs::path BinDir() {
  const char* v = std::getenv("CARF_BIN_DIR");
  return v ? fs::path(v) : fs::path();
}

inline fs::path SourceDir() {
  const char* v = std::getenv("CARF_SOURCE_DIR");
  return v ? fs::path(v) : fs::path();
}

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr merged
};

inline CommandResult RunCommand(const std::string& command) {
  CommandResult result;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  std::array<char, 4096> buffer{};
  size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

inline std::string Quote(const fs::path& p) { return "'" + p.string() + "'"; }

// Runs a stage function with its check flag set and returns the reported line, or "no outcome".
template <typename Run>
std::string CheckLine(Run&& run) {
  try {
    run();
  } catch (const StageCheckOutcome& c) {
    return c.what();
  }
  return "no outcome";
}

}  // namespace carf::testing
