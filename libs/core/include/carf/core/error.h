// Typed errors used at every library boundary.
//
// Libraries throw; apps catch once (see app.h) and turn the error into a
// one-line message and an exit code:
//   InputError   -> 2  (bad input or usage: missing files, corrupt data, bad flags)
//   Error        -> 1  (a runtime failure: a reconstruction that failed, I/O errors)
// Internal invariants use CARF_ASSERT, which also throws (never aborts) so a
// bug in one stage still leaves the workspace intact.
#pragma once

#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace carf {

// Exit codes shared by all executables.
enum class ExitCode : int { kOk = 0, kFailure = 1, kBadInput = 2 };

// A runtime failure (exit code 1).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  virtual ExitCode exit_code() const { return ExitCode::kFailure; }
};

// Bad input or usage (exit code 2): the user can fix it by changing inputs.
class InputError : public Error {
 public:
  explicit InputError(const std::string& message) : Error(message) {}
  ExitCode exit_code() const override { return ExitCode::kBadInput; }
};

// A computation that ran but produced no usable result (exit code 1), e.g.
// a mapper that registered no image.
class ReconstructionError : public Error {
 public:
  explicit ReconstructionError(const std::string& message) : Error(message) {}
};

// A violated internal invariant (exit code 1): a bug, not bad input.
class InternalError : public Error {
 public:
  explicit InternalError(const std::string& message) : Error(message) {}
};

template <typename... Args>
[[noreturn]] void ThrowInput(fmt::format_string<Args...> format, Args&&... args) {
  throw InputError(fmt::format(format, std::forward<Args>(args)...));
}

template <typename... Args>
[[noreturn]] void ThrowError(fmt::format_string<Args...> format, Args&&... args) {
  throw Error(fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace carf

#define CARF_ASSERT(cond)                                                          \
  do {                                                                             \
    if (!(cond)) {                                                                 \
      throw ::carf::InternalError(                                                 \
          ::fmt::format("internal error: {} failed at {}:{}", #cond, __FILE__, __LINE__)); \
    }                                                                              \
  } while (0)
