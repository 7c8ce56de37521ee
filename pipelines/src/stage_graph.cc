#include "carf/pipelines/stage_graph.h"

#include <algorithm>
#include <optional>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/masks/mask_sources.h"
#include "carf/masks/queries.h"

namespace carf::pipelines {

const std::vector<std::string>& StageNames() {
  static const std::vector<std::string> kNames = {"sfm", "pretrain", "import_masks", "mine_pairs", "train", "render", "eval"};
  return kNames;
}

std::vector<std::string> SplitWords(const std::string& text) {
  std::vector<std::string> words;
  std::string word;
  for (char c : text + " ") {
    if (c == ' ') {
      if (!word.empty()) words.push_back(word);
      word.clear();
    } else {
      word += c;
    }
  }
  return words;
}

std::string StageNameList() {
  std::string list;
  for (const std::string& n : StageNames()) list += (list.empty() ? "" : ", ") + n;
  return list;
}

PipelineOptions ResolveDefaults(PipelineOptions o) {
  const fs::path parent = fs::absolute(o.images_dir).lexically_normal().parent_path();
  if (o.workspace.empty()) o.workspace = parent / "carf_workspace";
  // Absolute: a batch job starts in another folder, possibly on another machine.
  o.workspace = fs::absolute(o.workspace).lexically_normal();
  std::error_code ec;  // a path the system refuses (too long, ...) has no masks beside it
  if (o.masks_dir.empty() && fs::is_directory(parent / "masks", ec)) o.masks_dir = parent / "masks";
  return o;
}

namespace {
std::vector<StageNode> BuildGraph(const PipelineOptions& o);
}  // namespace

std::vector<StageNode> BuildStageGraph(const PipelineOptions& o) {
  // A path the system refuses to look at (too long, a loop of links, no
  // permission) is the user's input, said with the path, not a crash.
  try {
    return BuildGraph(o);
  } catch (const fs::filesystem_error& e) {
    ThrowInput("{}", e.what());
  }
}

namespace {

std::vector<StageNode> BuildGraph(const PipelineOptions& o) {
  if (o.colmap_workspace.empty() && !fs::is_directory(o.images_dir)) ThrowInput("{}: no such folder of images", o.images_dir.string());
  if (!o.colmap_workspace.empty() && !fs::is_directory(o.colmap_workspace)) {
    ThrowInput("--colmap-workspace {}: no such folder", o.colmap_workspace.string());
  }
  if (o.colmap_workspace.empty() && ListImageFiles(o.images_dir).empty()) {
    ThrowInput("{} holds no images (jpg, png, tif, bmp)", o.images_dir.string());
  }
  if (!o.masks_dir.empty() && !fs::exists(o.masks_dir)) ThrowInput("--masks {}: no such folder or file", o.masks_dir.string());
  // The queries and the masks' structure are read now, before any stage runs:
  // a bad file found by the import after SfM and pretraining would cost minutes.
  const bool reflerf = !o.masks_dir.empty() && masks::DetectMaskFormat(o.masks_dir) == masks::MaskFormat::kRefLerf;
  std::optional<masks::QuerySet> queries;
  if (o.queries_file.empty()) {
    if (!reflerf) ThrowInput("give QUERIES_TXT (only Ref-LERF masks, json/ and gt_mask/, bring their own queries)");
  } else {
    if (reflerf) ThrowInput("--masks {} is a Ref-LERF folder, whose sentences are the queries: give no QUERIES_TXT", o.masks_dir.string());
    if (!fs::is_regular_file(o.queries_file)) ThrowInput("{}: no such queries file", o.queries_file.string());
    queries = masks::ReadQueriesFile(o.queries_file);
  }
  if (!o.masks_dir.empty()) masks::ReadMaskSource(o.masks_dir, masks::MaskFormat::kAuto, queries ? &*queries : nullptr);
  if (!o.test_views_file.empty() && !fs::is_regular_file(o.test_views_file)) ThrowInput("--test-views {}: no such file", o.test_views_file.string());
  if (!o.ground_truth.empty() && !fs::is_directory(o.ground_truth)) ThrowInput("--ground-truth {}: no such folder", o.ground_truth.string());
  if (o.preset != "quick" && o.preset != "paper") ThrowInput("--preset must be quick or paper, got '{}'", o.preset);
  for (const std::string& s : o.force) {
    if (std::find(StageNames().begin(), StageNames().end(), s) == StageNames().end()) ThrowInput("--force {}: no such stage", s);
  }
  const std::string ws = o.workspace.string();
  auto common = [&](std::vector<std::string> a) {
    if (o.verbosity < 0) a.push_back("-q");
    if (o.verbosity > 0) a.push_back("-v");
    return a;
  };
  auto test_views = [&](std::vector<std::string> a) {
    if (!o.test_views_file.empty()) {
      a.push_back("--test-views");
      a.push_back(fs::absolute(o.test_views_file).string());
    }
    return a;
  };
  std::vector<StageNode> g;
  if (o.colmap_workspace.empty()) {
    std::vector<std::string> a = {"--images", fs::absolute(o.images_dir).string(), "--workspace", ws};
    if (o.single_camera) a.push_back("--single-camera");
    g.push_back({"sfm", "carf_sfm", common(a), {}, "IMAGES_DIR", "images/, colmap/", true});
  } else {
    std::vector<std::string> a = {"--colmap-workspace", fs::absolute(o.colmap_workspace).string(), "--workspace", ws};
    // A model without its photos beside it (e.g. ground-truth poses): the
    // photos are IMAGES_DIR.
    if (!fs::is_directory(o.colmap_workspace / "images") && fs::is_directory(o.images_dir)) {
      a.push_back("--colmap-images");
      a.push_back(fs::absolute(o.images_dir).string());
    }
    g.push_back({"sfm", "carf_sfm", common(a), {}, "the COLMAP project", "images/, colmap/", true});
  }
  std::vector<std::string> pretrain = {"--workspace", ws, "--device", o.device};
  if (o.preset == "quick") pretrain.push_back("--quick");
  g.push_back({"pretrain", "carf_pretrain", common(test_views(pretrain)), {"sfm"}, "colmap/undistorted", "gaussians/", true});
  std::vector<std::string> import = {"--workspace", ws, "--masks", o.masks_dir.empty() ? std::string() : fs::absolute(o.masks_dir).string()};
  if (!o.queries_file.empty()) {
    import.push_back("--queries");
    import.push_back(fs::absolute(o.queries_file).string());
  }
  g.push_back({"import_masks", "carf_import_masks", common(import), {"sfm"}, "QUERIES_TXT, masks", "queries.json, masks/", true});
  g.push_back({"mine_pairs", "carf_mine_pairs", common({"--workspace", ws}), {"sfm"}, "colmap/", "pairs/", true});
  g.push_back({"train", "carf_train", common(test_views({"--workspace", ws, "--preset", o.preset, "--device", o.device})),
               {"pretrain", "import_masks", "mine_pairs"}, "gaussians/, queries.json, masks/, pairs/", "field/", true});
  g.push_back({"render", "carf_query", common({"--workspace", ws, "--all-queries"}), {"train"}, "field/", "renders/", true});
  if (!o.ground_truth.empty()) {
    g.push_back({"eval", "carf_eval", common({"--workspace", ws, "--ground-truth", fs::absolute(o.ground_truth).string()}),
                 {"train"}, "field/, ground truth", "eval/", true});
  }
  for (StageNode& n : g) {
    if (std::find(o.force.begin(), o.force.end(), n.name) != o.force.end()) n.args.push_back("--force");
  }
  for (const std::string& spec : o.stage_args) {
    const size_t eq = spec.find('=');
    const std::string stage = spec.substr(0, eq);
    if (eq == std::string::npos || std::find(StageNames().begin(), StageNames().end(), stage) == StageNames().end()) {
      ThrowInput("--stage-args '{}': expected STAGE=ARGS with STAGE one of {}", spec, StageNameList());
    }
    for (StageNode& n : g) {
      if (n.name != stage) continue;
      const std::vector<std::string> words = SplitWords(spec.substr(eq + 1));
      n.args.insert(n.args.end(), words.begin(), words.end());
    }
  }
  return g;
}

}  // namespace

}  // namespace carf::pipelines
