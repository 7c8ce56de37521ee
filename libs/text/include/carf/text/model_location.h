// Where the toolkit looks for the text model.
//
//   1. an explicit folder (the apps' --text-model DIR)
//   2. $CARF_TEXT_MODEL
//   3. <models dir>/all-MiniLM-L6-v2, where <models dir> is $CARF_MODELS_DIR,
//      else $XDG_DATA_HOME/carf/models, else ~/.local/share/carf/models
//
// scripts/fetch_text_model.sh installs the default model into (3).
#pragma once

#include <filesystem>
#include <string>

namespace carf::text {

inline constexpr const char kDefaultTextModelName[] = "all-MiniLM-L6-v2";

std::filesystem::path DefaultModelsDir();
std::filesystem::path DefaultTextModelDir();

// The folder to load: `explicit_dir` when non-empty, else the environment,
// else the default. Does not check that it exists (TextEncoder::Load does).
std::filesystem::path ResolveTextModelDir(const std::string& explicit_dir = {});

}  // namespace carf::text
