// Fuzz targets for the parsers of user files (docs/reliability.md).
//
// A target is a function of the input bytes, declared with
//
//   CARF_FUZZ_TARGET(colmap_cameras_bin) { ... input.WriteFile("cameras.bin") ... }
//
// It writes the bytes where the parser expects its file (a scratch folder of
// this process, emptied before every input), calls the real reader, and
// states the contract with ExpectValueOrInputError: the reader returns a
// value or throws carf::InputError whose message names the file (or, for an
// error in a companion the file refers to, that companion's path). Anything
// else (another exception type, a message without the file) is a violation.
// Crashes and sanitizer reports are found by the build itself.
//
// The same target files build two ways:
//   - with libFuzzer (scripts/fuzz.sh, clang, CARF_FUZZ=ON): one executable
//     per target, libfuzzer_main.cc dispatching to the target named at
//     compile time; a violation aborts, which libFuzzer reports as a crash;
//   - in the ordinary build: test_fuzz_replay runs every target over its
//     seed corpus and the regression inputs of crashes found (tests/fuzz/corpus/
//     and tests/fuzz/regressions/); a violation fails the test.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

namespace carf::fuzz {

namespace fs = std::filesystem;

// The bytes of one input, and the folder the target may write files into.
class FuzzInput {
 public:
  FuzzInput(const uint8_t* data, size_t size);
  std::string_view bytes() const { return {reinterpret_cast<const char*>(data_), size_}; }
  // The scratch folder (fresh for this input).
  const fs::path& dir() const;
  // Writes the input's bytes to dir()/relative (parents created); returns the path.
  fs::path WriteFile(const fs::path& relative) const;
  // Writes other content to dir()/relative (companions of the fuzzed file).
  fs::path WriteOther(const fs::path& relative, std::string_view content) const;

 private:
  const uint8_t* data_;
  size_t size_;
};

// Thrown (replay) or printed before abort() (libFuzzer) when a target's contract breaks.
class Violation : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};
[[noreturn]] void ReportViolation(const std::string& what);

// Runs `read`; passes when it returns or throws carf::InputError whose
// message names `file` (its file name) or another file of the input (its path).
void ExpectValueOrInputError(const fs::path& file, const std::function<void()>& read);

// What the last ExpectValueOrInputError saw (the replay test requires seeds to parse).
enum class Outcome { kValue, kInputError };
Outcome LastOutcome();
const std::string& LastError();

using TargetFunction = void (*)(const FuzzInput&);
bool RegisterTarget(const char* name, TargetFunction fn);
const std::map<std::string, TargetFunction>& Targets();

// True in the libFuzzer build (violations abort instead of throwing).
void SetAbortOnViolation(bool abort_on_violation);

}  // namespace carf::fuzz

#define CARF_FUZZ_TARGET(name)                                                                  \
  static void CarfFuzzTarget_##name(const ::carf::fuzz::FuzzInput& input);                     \
  [[maybe_unused]] static const bool kCarfFuzzRegistered_##name =                              \
      ::carf::fuzz::RegisterTarget(#name, &CarfFuzzTarget_##name);                             \
  static void CarfFuzzTarget_##name([[maybe_unused]] const ::carf::fuzz::FuzzInput& input)
