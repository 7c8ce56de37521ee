#include "carf/core/app.h"

#include <cstdio>
#include <filesystem>
#include <exception>

#include <CLI/CLI.hpp>

#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/core/stage_check.h"

namespace carf {

int RunApp(const std::string& app_name, const std::function<int()>& body) {
  try {
    return body();
  } catch (const StageCheckOutcome& c) {  // --check: the decision, not an error
    std::printf("%s\n", c.what());
    return c.exit_code();
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0 in CLI11.
    if (e.get_exit_code() == 0) return 0;
    std::fprintf(stderr, "%s: error: %s (see --help)\n", app_name.c_str(), e.what());
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", app_name.c_str(), e.what());
    return static_cast<int>(e.exit_code());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", app_name.c_str(), e.what());
    return static_cast<int>(ExitCode::kFailure);
  }
}

bool ParseCommandLine(CLI::App& app, int argc, char** argv, int* exit_code) {
  // Every executable names itself by its file name ("carf_synth: error: ..."),
  // not by the path it was started by.
  if (app.get_name().empty() && argc > 0 && argv[0]) app.name(std::filesystem::path(argv[0]).filename().string());
  try {
    app.parse(argc, argv);
    return true;
  } catch (const CLI::CallForHelp& e) {
    *exit_code = app.exit(e);
    return false;
  } catch (const CLI::CallForAllHelp& e) {
    *exit_code = app.exit(e);
    return false;
  } catch (const CLI::CallForVersion& e) {
    *exit_code = app.exit(e);
    return false;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: error: %s (see --help)\n", app.get_name().c_str(), e.what());
    *exit_code = static_cast<int>(ExitCode::kBadInput);
    return false;
  }
}

void CommonFlags::Add(CLI::App& app) {
  app.add_flag("-v,--verbose", verbose, "Log debug messages (including COLMAP's output)");
  app.add_flag("-q,--quiet", quiet, "Log warnings and errors only");
}

void CommonFlags::Apply() const {
  log::Init(quiet ? log::Verbosity::kQuiet
                  : (verbose ? log::Verbosity::kVerbose : log::Verbosity::kNormal));
}

}  // namespace carf
