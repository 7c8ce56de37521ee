// The scenes table of carf_batch (docs/cluster.md), read with each row
// checked as carf_pipeline checks its input; the companions a row may name
// (a scene's images and queries) exist beside it.
#include <sstream>
#include <string>

#include "carf/pipelines/batch.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {
namespace {

// A field naming a path outside the scratch folder ("/", "../..") makes the
// row's check list the host's own folders: a legitimate input (an images
// folder is listed recursively), but a walk of the machine, not the table's
// parsing, and far slower than an input may take. Such tables are not run.
bool NamesPathsOutside(std::string_view bytes) {
  std::istringstream in{std::string(bytes)};
  for (std::string line; std::getline(in, line);) {
    std::istringstream fields(line);
    for (std::string f; std::getline(fields, f, '\t');) {
      if ((!f.empty() && f[0] == '/') || f.find("..") != std::string::npos) return true;
    }
  }
  return false;
}

}  // namespace

CARF_FUZZ_TARGET(scenes_tsv) {
  if (NamesPathsOutside(input.bytes())) return;
  input.WriteOther("s/images/view_000.png", "not decoded: the table's check lists image files by name");
  input.WriteOther("s/queries.txt", TinyQueries().at("queries.txt"));
  const fs::path file = input.WriteFile("scenes.tsv");
  ExpectValueOrInputError(file, [&] { pipelines::ReadScenesTable(file); });
}

}  // namespace carf::fuzz
