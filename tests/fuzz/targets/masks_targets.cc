// queries.txt / queries.json and the pseudo-mask layouts carf_import_masks
// reads: candidates.json, COCO (RLE and polygons), Ref-LERF JSON. Every mask
// an entry names is loaded, so the segmentation decoders are fuzzed too.
#include <fstream>

#include "carf/core/files.h"
#include "carf/masks/mask_sources.h"
#include "carf/masks/queries.h"
#include "fuzz_target.h"
#include "seed_models.h"

namespace carf::fuzz {
namespace {

const masks::QuerySet& Queries() {
  static const masks::QuerySet queries = [] {
    std::istringstream in(TinyQueries().at("queries.txt"));
    return masks::ParseQueriesText(in, "queries.txt");
  }();
  return queries;
}

void LoadEverything(const masks::MaskSource& source) {
  for (const auto& entry : source.entries) {
    for (const auto& candidate : entry.candidates) {
      bool thresholded = false;
      candidate.load(8, 6, &thresholded);
    }
  }
}

}  // namespace

CARF_FUZZ_TARGET(queries_txt) {
  const fs::path file = input.WriteFile("queries.txt");
  ExpectValueOrInputError(file, [&] { masks::ReadQueriesFile(file); });
}

CARF_FUZZ_TARGET(queries_json) {
  const fs::path file = input.WriteFile("queries.json");
  ExpectValueOrInputError(file, [&] { masks::ParseQueriesJson(ReadJsonFile(file), file.string()); });
}

CARF_FUZZ_TARGET(candidates_json) {
  input.WriteOther("masks/q000/view_000_0.png", TinyMasks().at("mask.png"));
  input.WriteOther("masks/q000/view_000_1.png", TinyMasks().at("mask.png"));
  const fs::path file = input.WriteFile("masks/candidates.json");
  ExpectValueOrInputError(file, [&] {
    LoadEverything(masks::ReadMaskSource(input.dir() / "masks", masks::MaskFormat::kCandidates, &Queries()));
  });
}

CARF_FUZZ_TARGET(coco_json) {
  const fs::path file = input.WriteFile("masks.json");
  ExpectValueOrInputError(file, [&] {
    LoadEverything(masks::ReadMaskSource(file, masks::MaskFormat::kCoco, &Queries()));
  });
}

CARF_FUZZ_TARGET(reflerf_json) {
  input.WriteOther("reflerf/gt_mask/mask.png", TinyMasks().at("mask.png"));
  const fs::path file = input.WriteFile("reflerf/json/view_000.json");
  ExpectValueOrInputError(file, [&] {
    LoadEverything(masks::ReadMaskSource(input.dir() / "reflerf", masks::MaskFormat::kRefLerf, nullptr));
  });
}

}  // namespace carf::fuzz
