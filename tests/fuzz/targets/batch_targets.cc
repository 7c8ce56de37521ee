// The scenes table of carf_batch (docs/cluster.md), read with each row
// checked as carf_pipeline checks its input; the companions a row may name
// (a scene's images and queries) exist beside it.
#include "carf/pipelines/batch.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {

CARF_FUZZ_TARGET(scenes_tsv) {
  input.WriteOther("s/images/view_000.png", "not decoded: the table's check lists image files by name");
  input.WriteOther("s/queries.txt", TinyQueries().at("queries.txt"));
  const fs::path file = input.WriteFile("scenes.tsv");
  ExpectValueOrInputError(file, [&] { pipelines::ReadScenesTable(file); });
}

}  // namespace carf::fuzz
