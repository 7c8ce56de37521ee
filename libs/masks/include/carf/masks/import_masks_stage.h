// The `masks` stage of a workspace (carf_import_masks): reads the queries and
// the pseudo masks in one of the layouts of mask_sources.h, checks each mask
// against the workspace's registered images, brings it into the undistorted
// frame (frame_warp.h), reduces candidate sets by voting
// (candidate_voting.h) and writes
//   ws/masks/<query_id>/<image_stem>.png   8-bit, 0..255 = confidence
//   ws/masks/manifest.json                  per mask: source, confidence, candidate; per query: coverage
//   ws/queries.json                         queries.h
//
// Frame rule, per mask: the size of the original image (colmap/sparse/0,
// ws/images) -> warped into the undistorted frame; the size of the
// undistorted image -> taken as is; any other size -> InputError, or with
// options.resize resized nearest-neighbour to the original size, then warped.
//
// Nothing is written unless the whole import succeeds: every output is built
// in a staging folder and swapped in at the end. Bad input (unknown images
// or query ids, wrong sizes, corrupt files) is an InputError naming the file;
// the first one in input order is reported.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/masks/candidate_voting.h"
#include "carf/masks/mask_sources.h"

namespace carf::masks {

inline constexpr const char* kMasksStageName = "masks";

struct ImportMasksOptions {
  std::filesystem::path workspace;
  std::filesystem::path queries_file;  // queries.txt; empty for reflerf
  std::filesystem::path masks;         // folder (png, candidates, reflerf) or .json (coco)
  MaskFormat format = MaskFormat::kAuto;
  VotingOptions voting;                // candidate voting (max area fraction 0.15)
  bool resize = false;                 // resample masks of any other size (nearest neighbour)
  bool keep_empty = false;             // store empty masks as "no object in this view"
  bool force = false;                  // run even when up to date
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
  void Check() const;                  // InputError on bad options
};

struct QueryCoverage {
  std::string id;
  std::string text;
  size_t num_views = 0;         // views with a stored mask (empty ones included)
  size_t num_empty = 0;         // stored empty masks (keep_empty)
  double mean_area_fraction = 0.0;  // over stored masks
  size_t num_warnings = 0;
  std::vector<std::string> views_without_mask;
};

struct ImportMasksResult {
  bool skipped_up_to_date = false;
  MaskFormat format = MaskFormat::kPng;
  size_t num_images = 0;        // registered images of the workspace
  size_t num_entries = 0;       // (query, image) entries in the input
  size_t num_masks = 0;         // written
  size_t num_empty_kept = 0;
  size_t num_empty_skipped = 0;
  size_t num_no_candidate = 0;  // every candidate above the area cap
  size_t num_unregistered = 0;  // entries naming a photo SfM did not register (skipped)
  size_t num_warped = 0;        // original frame, warped
  size_t num_resized = 0;
  size_t num_thresholded = 0;
  std::vector<QueryCoverage> queries;
  std::vector<std::string> warnings;
  double seconds = 0.0;
};

// Throws InputError for bad input (nothing written), Error on I/O failure
// (recorded as the stage's last_failure).
ImportMasksResult RunImportMasksStage(const ImportMasksOptions& options);

// The summary table the app prints (ends with a newline).
std::string FormatImportMasksSummary(const ImportMasksResult& result);

}  // namespace carf::masks
