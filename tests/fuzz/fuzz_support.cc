// The harness behind CARF_FUZZ_TARGET: scratch folder, contract check, registry.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <typeinfo>

#include "carf/core/error.h"
#include "fuzz_target.h"

namespace carf::fuzz {
namespace {

bool g_abort_on_violation = false;
Outcome g_last_outcome = Outcome::kValue;
std::string g_last_error;

// One folder per process, in memory when /dev/shm exists (inputs are written
// thousands of times a second); removed when the process exits normally.
const fs::path& ScratchRoot() {
  static const fs::path root = [] {
    const fs::path base = fs::is_directory("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    fs::path dir = base / ("carf_fuzz_" + std::to_string(::getpid()));
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(ScratchRoot(), ec);
    });
    return dir;
  }();
  return root;
}

void WriteBytes(const fs::path& path, std::string_view bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) ReportViolation("harness: cannot write " + path.string());
}

std::map<std::string, TargetFunction>& Registry() {
  static std::map<std::string, TargetFunction> targets;
  return targets;
}

}  // namespace

FuzzInput::FuzzInput(const uint8_t* data, size_t size) : data_(data), size_(size) {
  std::error_code ec;
  fs::remove_all(ScratchRoot(), ec);
  fs::create_directories(ScratchRoot());
}

const fs::path& FuzzInput::dir() const { return ScratchRoot(); }

fs::path FuzzInput::WriteFile(const fs::path& relative) const {
  const fs::path path = dir() / relative;
  WriteBytes(path, bytes());
  return path;
}

fs::path FuzzInput::WriteOther(const fs::path& relative, std::string_view content) const {
  const fs::path path = dir() / relative;
  WriteBytes(path, content);
  return path;
}

void ReportViolation(const std::string& what) {
  if (g_abort_on_violation) {
    std::fprintf(stderr, "carf fuzz: contract violated: %s\n", what.c_str());
    std::fflush(stderr);
    std::abort();
  }
  throw Violation(what);
}

void ExpectValueOrInputError(const fs::path& file, const std::function<void()>& read) {
  const std::string name = file.filename().string();
  g_last_outcome = Outcome::kValue;
  g_last_error.clear();
  try {
    read();
  } catch (const InputError& e) {
    g_last_outcome = Outcome::kInputError;
    g_last_error = e.what();
    const std::string message = e.what();
    // The fuzzed file by name, or another file of the input by path (a mask
    // file candidates.json names, the images.txt a cameras.txt contradicts).
    if (message.find(name) == std::string::npos && message.find(ScratchRoot().string()) == std::string::npos) {
      ReportViolation("the error does not name " + name + ": " + message);
    }
  } catch (const Violation&) {
    throw;
  } catch (const std::exception& e) {
    ReportViolation(std::string("reading ") + name + " threw " + typeid(e).name() + " (not an input error): " +
                    e.what());
  }
}

Outcome LastOutcome() { return g_last_outcome; }
const std::string& LastError() { return g_last_error; }

bool RegisterTarget(const char* name, TargetFunction fn) {
  Registry()[name] = fn;
  return true;
}

const std::map<std::string, TargetFunction>& Targets() { return Registry(); }

void SetAbortOnViolation(bool abort_on_violation) { g_abort_on_violation = abort_on_violation; }

}  // namespace carf::fuzz
