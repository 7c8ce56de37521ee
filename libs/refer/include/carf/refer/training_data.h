// Everything carf_train reads from a workspace, checked and brought into the
// trainer's form (trainer.h): the pretrained Gaussians, the training views at
// the training resolution (the recorded test split removed), the queries with
// their word states (text encoder, cached in ws/text_cache), the pseudo masks
// of the training views, and the GCLA pairs.
//
// Missing inputs are InputError naming the file and the stage that makes it;
// nothing is written except text-cache entries.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/masks/queries.h"
#include "carf/refer/camera_descriptor.h"
#include "carf/refer/field_io.h"
#include "carf/refer/trainer.h"
#include "carf/splat/gaussians.h"
#include "carf/splat/raster_camera.h"

namespace carf {
class Workspace;
}
namespace carf::text {
class TextEncoder;
}

namespace carf::refer {

namespace fs = std::filesystem;

// The LERF canonical phrases (--selection lerf).
inline const std::vector<std::string> kCanonicalPhrases = {"object", "things", "stuff", "texture"};

struct TrainDataOptions {
  int max_side = 0;            // longest side of the training renders; 0 = undistorted size
  double min_overlap = 0.3;    // GCLA partners
  bool need_pairs = true;      // --views > 1
  std::vector<std::string> test_views;  // the resolved split (core/test_split.h)
  // Query ids not to train on (--hold-out-queries): their masks are unused,
  // so carf_eval can score their phrasings as unseen text.
  std::vector<std::string> held_out_queries;
};

struct TrainingData {
  splat::GaussianSet gaussians;
  std::vector<splat::RasterCamera> cameras;  // per TrainingSet::views entry
  TrainingSet set;
  CameraStats camera_stats;
  PositionNormalisation positions;
  std::vector<std::string> skipped_queries;   // no mask on a training view
  std::vector<std::string> unpaired_queries;  // masks but no valid pair (single view)
  std::vector<masks::Query> held_out;         // TrainDataOptions::held_out_queries, in file order
  size_t num_masks = 0, num_test_masks_ignored = 0, num_held_out_masks = 0, num_pairs = 0;
};

// The word states' standardisation (FieldConfig::text_standardise; TextStats
// in field_io.h): per dimension, the mean and standard deviation over every
// word of the training queries.
TextStats TextStatsOf(const TrainingSet& set);
// words (L x H) = (words - mean) / scale, row by row.
void StandardiseWords(const TextStats& stats, Mat<float>* words);
// Every query's and canonical phrase's words of `set`.
void StandardiseWords(const TextStats& stats, TrainingSet* set);

// The model's image names (undistorted model), sorted.
std::vector<std::string> WorkspaceImageNames(const Workspace& ws);

TrainingData LoadTrainingData(const Workspace& ws, const TrainDataOptions& options, const text::TextEncoder& encoder);

// Centre and scale from the 1st-99th percentiles of the centres per axis (so
// floaters do not set the scale); scale = the largest half-range.
PositionNormalisation NormalisationOf(const splat::GaussianSet& gaussians);
Mat<float> NormalisedPositions(const splat::GaussianSet& gaussians, const PositionNormalisation& n);
RowVec<float> StandardisedCamera(const CameraStats& stats, const splat::RasterCamera& camera);

// Word states (L x H, without [CLS]/[SEP]) of a text; InputError when it has no word.
Mat<float> WordStates(const text::TextEncoder& encoder, const fs::path& cache_dir, const std::string& text);

}  // namespace carf::refer
