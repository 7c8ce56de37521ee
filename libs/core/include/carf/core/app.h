// Shared main() plumbing for the executables in apps/: runs the body, maps
// errors to a one-line message on stderr and the exit code of error.h.
#pragma once

#include <functional>
#include <string>

namespace CLI { class App; }

namespace carf {

// Runs `body` and returns the process exit code. Catches carf::Error
// (its exit code), CLI11 parse errors (2), std::exception (1).
int RunApp(const std::string& app_name, const std::function<int()>& body);

// Parses the command line. Returns true to go on; false when the app must
// exit with *exit_code (0 after printing --help, 2 after a one-line usage
// error on stderr).
bool ParseCommandLine(CLI::App& app, int argc, char** argv, int* exit_code);

// Adds --verbose/--quiet to an app and configures logging after parsing.
struct CommonFlags {
  bool verbose = false;
  bool quiet = false;
  void Add(CLI::App& app);
  void Apply() const;
};

}  // namespace carf
