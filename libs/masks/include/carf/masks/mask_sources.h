// Readers of the pseudo-mask layouts carf_import_masks accepts (docs/masks.md).
// Each turns its input into a list of MaskEntry: one (query, image) with one
// or more candidate masks, each loaded lazily (decoding happens on the
// importer's worker threads). Readers check structure only (files exist,
// JSON is well-formed, ids are known); masks are decoded and their sizes
// checked when loaded.
//
//   png        DIR/<query_id>/<image_stem>.<png|jpg|...>     one mask each
//   candidates DIR/candidates.json + DIR/<files>             K masks, voted
//              {"format": "carf-mask-candidates", "version": 1,
//               "entries": [{"query": "q000", "image": "view_001.png",
//                            "candidates": [{"file": "q000/view_001_0.png", "confidence": 0.9}, ...]}]}
//              ("file" relative to DIR; the layout carf_synth --candidates writes)
//   coco       FILE.json: {"images": [{"id", "file_name", "width", "height"}],
//                          "categories": [{"id", "name"}],
//                          "annotations": [{"image_id" | "file_name" | "image",
//                                           "query_id" | "query" | "category_id",
//                                           "segmentation": RLE | polygons, "score"}]}
//              or a bare list of annotations naming "file_name"/"image" and "query_id"/"query".
//              Several annotations of one (query, image) are candidates, voted.
//   reflerf    DIR/json/<image_stem>.json: {"object": [{"category", "segmentation": "<file in gt_mask/>",
//                                                      "sentence": ["...", ...]}]}
//              DIR/gt_mask/<files>; yields the queries (one per distinct
//              (category, sentence), ids q000.. in order of first appearance,
//              object = category).
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "carf/masks/mask_image.h"
#include "carf/masks/queries.h"

namespace carf::masks {

enum class MaskFormat { kAuto, kPng, kCandidates, kCoco, kRefLerf };

MaskFormat ParseMaskFormat(const std::string& name);  // InputError on unknown names
std::string MaskFormatName(MaskFormat f);

// The format of `path` by its layout: a .json file -> coco;
// candidates.json inside -> candidates; json/ and gt_mask/ inside -> reflerf;
// any other folder -> png. InputError when the path does not exist.
MaskFormat DetectMaskFormat(const std::filesystem::path& path);

struct MaskCandidate {
  std::string source;        // a file, or "FILE.json: annotation 3", for messages and the manifest
  double confidence = 1.0;
  // Loads the mask; sets *thresholded when a lossy file had to be binarised.
  // Polygons without a known image size are rasterised at
  // (default_width, default_height): the workspace's original image size.
  std::function<MaskImage(int default_width, int default_height, bool* thresholded)> load;
};

struct MaskEntry {
  std::string query_id;
  std::string image;      // as written in the input (name or stem)
  std::string where;      // the file or JSON that named this entry
  bool vote = false;      // reduce candidates by voting (even when one is given)
  std::vector<MaskCandidate> candidates;
};

struct MaskSource {
  MaskFormat format = MaskFormat::kPng;
  std::filesystem::path path;
  std::vector<MaskEntry> entries;
  std::optional<QuerySet> queries;  // reflerf: the queries it defines
  std::vector<std::string> warnings;
};

// `queries` is required for every format but reflerf (where it must be null).
MaskSource ReadMaskSource(const std::filesystem::path& path, MaskFormat format, const QuerySet* queries);

}  // namespace carf::masks
