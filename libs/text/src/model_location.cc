#include "carf/text/model_location.h"

#include <cstdlib>

namespace carf::text {

namespace fs = std::filesystem;

namespace {
const char* NonEmptyEnv(const char* name) {
  const char* v = std::getenv(name);
  return (v && *v) ? v : nullptr;
}
}  // namespace

fs::path DefaultModelsDir() {
  if (const char* v = NonEmptyEnv("CARF_MODELS_DIR")) return fs::path(v);
  if (const char* v = NonEmptyEnv("XDG_DATA_HOME")) return fs::path(v) / "carf" / "models";
  if (const char* v = NonEmptyEnv("HOME")) return fs::path(v) / ".local" / "share" / "carf" / "models";
  return fs::path(".carf") / "models";
}

fs::path DefaultTextModelDir() { return DefaultModelsDir() / kDefaultTextModelName; }

fs::path ResolveTextModelDir(const std::string& explicit_dir) {
  if (!explicit_dir.empty()) return fs::path(explicit_dir);
  if (const char* v = NonEmptyEnv("CARF_TEXT_MODEL")) return fs::path(v);
  return DefaultTextModelDir();
}

}  // namespace carf::text
