// The SfM stage (`carf_sfm`): poses from photos with COLMAP, or an existing
// COLMAP project imported, into the workspace layout of design §4:
//
//   ws/images/                  the input images (hard links or copies)
//   ws/colmap/database.db       features and matches (when SfM ran here or was imported)
//   ws/colmap/sparse/0/         the largest reconstructed model (.bin)
//   ws/colmap/undistorted/      PINHOLE images + sparse/ model used for training
//
// Both entry points validate every input before touching the workspace, build
// all outputs in a staging folder and swap them in only on success; a failure
// leaves the previous content as it was.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "carf/core/workspace.h"

namespace carf::colmap {

namespace fs = std::filesystem;

struct SfmOptions {
  fs::path images_dir;                        // required
  std::string camera_model = "SIMPLE_RADIAL"; // any COLMAP model name (COLMAP's default)
  bool single_camera = false;                 // one camera shared by all images
  std::string camera_params;                  // known intrinsics, comma-separated in model order ("" = estimate)
  bool fix_intrinsics = false;                // keep intrinsics fixed in bundle adjustment (needs camera_params)
  int max_image_size = 3200;                  // longest side for feature extraction and undistorted images
  std::string matcher = "auto";               // auto | exhaustive | sequential | vocab_tree
  int exhaustive_limit = 200;                 // auto: exhaustive up to this many images, else sequential
  int sequential_overlap = 10;                // sequential matcher: neighbours per image
  fs::path vocab_tree;                        // vocab_tree matcher: user-supplied tree file
  int num_threads = -1;                       // COLMAP threads (-1 = all)
  std::string colmap_binary;                  // "" = $CARF_COLMAP or colmap on PATH
  bool force = false;                         // rerun even when the workspace is up to date
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing

  // Throws InputError on invalid combinations.
  void Check() const;
  nlohmann::json ToJson() const;
};

struct ImportOptions {
  fs::path colmap_dir;       // a COLMAP project: a model folder, or a folder with sparse/ (and images/)
  fs::path images_dir;       // "" = <colmap_dir>/images
  int max_image_size = -1;   // downscale undistorted images (longest side); -1 keeps the size
  std::string colmap_binary;
  bool force = false;        // re-import even when the workspace is up to date
  bool check = false;  // --check: report up to date / would run (StageCheckOutcome), change nothing
  void Check() const;
  nlohmann::json ToJson() const;
};

struct SfmSummary {
  std::string mode;                  // "sfm" or "import"
  int num_input_images = 0;
  int num_registered_images = 0;
  int num_points3D = 0;
  int num_models = 0;                // models the mapper produced (sfm mode)
  double mean_reprojection_error_px = 0.0;  // over all observations, our camera models
  double mean_track_length = 0.0;
  bool undistorted_by_colmap = false;
  double seconds = 0.0;
  bool up_to_date = false;           // nothing was run: the workspace already had these results
  nlohmann::json ToJson() const;
  static SfmSummary FromJson(const nlohmann::json& j);
};

// Runs feature extraction, matching, mapping and undistortion. Throws
// InputError for bad inputs (before writing anything) and ReconstructionError
// when COLMAP registers no image.
SfmSummary RunSfm(const SfmOptions& options, const fs::path& workspace_dir);

// Imports an existing COLMAP project (bin or txt, distorted or not) without
// running SfM; undistorts with COLMAP when the cameras have distortion.
SfmSummary ImportColmapProject(const ImportOptions& options, const fs::path& workspace_dir);

// The model folder of a COLMAP project: `dir` itself, dir/sparse/<largest>,
// or dir/sparse. Throws InputError when none holds a model.
fs::path FindModelDirectory(const fs::path& dir);

}  // namespace carf::colmap
