// A command-line option that overrides a preset's value only when the user
// gave it (carf_pretrain --quick, carf_train --preset): the preset fills the
// options first, then ApplyTo() writes the flags that were on the command line.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace carf {

template <typename T>
struct FlagOverride {
  T value{};
  CLI::Option* option = nullptr;
  void Add(CLI::App& app, const std::string& name, const std::string& help) { option = app.add_option(name, value, help); }
  bool given() const { return option && option->count() > 0; }
  void ApplyTo(T* target) const {
    if (given()) *target = value;
  }
};

}  // namespace carf
