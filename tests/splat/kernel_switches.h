// Scoped switches of the CPU tile kernels for the tests (internal backend
// header: only the tests built against the splat sources use it).
#pragma once

#include <cstdlib>
#include <string>

#include "cpu/cpu_rasterizer.h"

namespace carf::splat::testing {

// Sets the tile kernels' factored-alpha switch for a scope (restored even
// when an assertion returns early).
class FactoredAlphaScope {
 public:
  explicit FactoredAlphaScope(bool on) : saved_(cpu::g_factored_alpha.load()) { cpu::g_factored_alpha = on; }
  ~FactoredAlphaScope() { cpu::g_factored_alpha = saved_; }
  FactoredAlphaScope(const FactoredAlphaScope&) = delete;
  FactoredAlphaScope& operator=(const FactoredAlphaScope&) = delete;

 private:
  bool saved_;
};

// Sets an environment variable for a scope, restoring its previous value.
class EnvScope {
 public:
  EnvScope(const char* name, const char* value) : name_(name) {
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) old_ = old;
    setenv(name, value, 1);
  }
  ~EnvScope() {
    if (had_) {
      setenv(name_.c_str(), old_.c_str(), 1);
    } else {
      unsetenv(name_.c_str());
    }
  }
  EnvScope(const EnvScope&) = delete;
  EnvScope& operator=(const EnvScope&) = delete;

 private:
  std::string name_, old_;
  bool had_ = false;
};

}  // namespace carf::splat::testing
