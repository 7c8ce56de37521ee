// Inference with a trained field (carf_query): for any text, including text
// never seen in training (embedded with the field's own text model), the
// per-Gaussian logits under each camera, their renders and the Gaussians a
// query selects.
//
// Per (text, view), under OUT/<id>/ (id: the trained query with that text, else t000, t001, ...):
//   <view>_mask.png     255 where the rendered logit >= 0 (pixels no Gaussian covers are outside)
//   <view>_heat.png     sigmoid(logit) through a colour map
//   <view>_overlay.png  the photo with the mask tinted (a black photo for cameras without one)
// --export-ply writes the query's 3D selection (FieldPredictor::Selection:
// the lift of the field's own masks on its training views) in the Inria
// layout.
//
// The render stage (--all-queries without --out): every trained query on the
// chosen views into WS/renders/ (the same files, and index.csv with one row
// per (query, view); also written into --out with --all-queries), staged and swapped in whole, and recorded in
// workspace.json as stage "render" with the field's fingerprint, so that a
// rerun with the same field and flags does nothing (--check asks, --force reruns).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/masks/mask_image.h"

namespace carf::refer {

namespace fs = std::filesystem;

struct QueryOptions {
  fs::path workspace;
  std::vector<std::string> texts;
  bool all_queries = false;        // every query the field was trained on (after texts)
  std::vector<std::string> views;  // image names or stems; empty with neither flag below: the test views
  bool train_views = false;        // every training view
  fs::path camera_file;            // a COLMAP cameras.txt with images.txt beside it
  fs::path out_dir;                // default WS/query
  fs::path export_ply;             // with several texts: one file per text, <stem>_<id>.ply
  fs::path text_model_dir;         // empty: the default
  std::string unseen_text = "object";  // how text no query was trained on is answered (field_predictor.h)
  bool write_images = true;
  bool keep_masks = false;         // return each mask in QueryViewResult::mask
  bool check = false, force = false;  // the render stage's --check and --force
};

struct QueryViewResult {
  std::string query_id, text, view;
  double area_fraction = 0;  // mask pixels / all pixels
  double max_logit = 0;
  masks::MaskImage mask;  // with keep_masks: 255 inside
};

struct QueryResult {
  std::vector<QueryViewResult> rows;
  std::vector<std::pair<fs::path, size_t>> exported;  // file, Gaussians written
  fs::path out_dir;
  size_t views = 0;         // views rendered per text
  bool up_to_date = false;  // the render stage was skipped
};

QueryResult RunQuery(const QueryOptions& options);

}  // namespace carf::refer
