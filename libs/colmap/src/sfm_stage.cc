#include "carf/colmap/sfm_stage.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/image_io.h"
#include "carf/core/log.h"
#include "carf/core/progress.h"
#include "carf/core/stage.h"
#include "carf/core/thread_pool.h"
#include "carf/core/workspace_layout.h"
#include "stage_common.h"

namespace carf::colmap {

namespace internal {

void RunWithProgress(const ColmapCli& cli, const std::string& label, const std::string& command,
                     const std::vector<std::string>& args, int expected_total) {
  ProgressBar bar(label, expected_total);
  cli.RunChecked(command, args, [&](const std::string& line) {
    int done = 0, total = 0;
    if (ParseColmapProgress(line, &done, &total)) {
      bar.SetTotal(total);
      bar.Set(done);
    }
  });
  bar.Finish();
}

void UndistortWithColmap(const ColmapCli& cli, const fs::path& images_dir, const fs::path& model_dir,
                         const fs::path& output_dir, int max_image_size, int num_images) {
  std::vector<std::string> args = {"--image_path", images_dir.string(), "--input_path", model_dir.string(),
                                   "--output_path", output_dir.string(), "--output_type", "COLMAP"};
  if (max_image_size > 0) {
    args.insert(args.end(), {"--max_image_size", std::to_string(max_image_size)});
  }
  RunWithProgress(cli, "undistort", "image_undistorter", args, num_images);
  // COLMAP keeps a SIMPLE_PINHOLE camera as it is (it has nothing to
  // undistort); training reads PINHOLE only, so such cameras are rewritten.
  Reconstruction out = ReadReconstruction(output_dir / "sparse");
  bool rewritten = false;
  for (auto& [id, camera] : out.cameras) {
    if (camera.model_id == CameraModelId::kSimplePinhole) {
      camera = Camera::Pinhole(id, camera.width, camera.height, camera.params[0], camera.params[0], camera.params[1],
                               camera.params[2]);
      rewritten = true;
    }
    if (camera.model_id != CameraModelId::kPinhole) {
      ThrowError("image_undistorter produced a {} camera, expected PINHOLE", camera.ModelName());
    }
  }
  if (rewritten) WriteReconstruction(out, output_dir / "sparse", DetectModelFormat(output_dir / "sparse"));
}

void WritePinholeCopy(const Reconstruction& rec, const fs::path& images_dir, const fs::path& output_dir) {
  Reconstruction out = rec;
  for (auto& [id, camera] : out.cameras) {
    if (camera.model_id == CameraModelId::kSimplePinhole) {
      camera = Camera::Pinhole(id, camera.width, camera.height, camera.params[0], camera.params[0],
                               camera.params[1], camera.params[2]);
    }
    CARF_ASSERT(camera.model_id == CameraModelId::kPinhole);
  }
  WriteReconstruction(out, output_dir / "sparse", ModelFormat::kBinary);
  for (const auto& [id, image] : rec.images) {
    LinkOrCopyFile(images_dir / image.name, output_dir / "images" / image.name);
  }
}

bool RecordedUpToDate(const Workspace& ws, const StageRun& run, const nlohmann::json& inputs,
                      const nlohmann::json& flags, bool force, bool check, SfmSummary* summary) {
  if (!run.UpToDate(inputs, flags, ws.Path(layout::kUndistortedModel), force, check)) return false;
  log::Info("sfm: workspace is up to date (same inputs and flags); use --force to rerun");
  *summary = SfmSummary::FromJson(ws.Stage("sfm").results);
  summary->up_to_date = true;
  return true;
}

Workspace OpenSfmWorkspace(const fs::path& dir, bool check, bool force) {
  if (!check) return Workspace::Open(dir, Workspace::Mode::kCreate);
  if (!fs::is_regular_file(dir / layout::kManifest)) ReportStageCheck(true, "sfm", force, "never run (no workspace yet)");
  return Workspace::Open(dir, Workspace::Mode::kReadOnly);
}

void CommitSfm(StageRun& run, const nlohmann::json& flags, const nlohmann::json& inputs, SfmSummary* summary) {
  summary->seconds = run.Seconds();
  run.Commit({"images", "colmap"}, flags, inputs, summary->ToJson());
}

void Summarise(const Reconstruction& rec, SfmSummary* s) {
  s->num_registered_images = static_cast<int>(rec.images.size());
  s->num_points3D = static_cast<int>(rec.points3D.size());
  const double err = rec.MeanReprojectionError();
  s->mean_reprojection_error_px = std::isfinite(err) ? err : 0.0;
  s->mean_track_length = rec.MeanTrackLength();
}

}  // namespace internal

namespace {

std::vector<double> ParseParams(const std::string& text) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      values.push_back(std::stod(item, &used));
      if (item.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      ThrowInput("--camera-params: '{}' is not a number", item);
    }
  }
  return values;
}

std::string ResolveMatcher(const SfmOptions& o, size_t num_images) {
  if (o.matcher != "auto") return o.matcher;
  return static_cast<int>(num_images) <= o.exhaustive_limit ? "exhaustive" : "sequential";
}

// The threads every stage uses (CARF_NUM_THREADS, else the CPUs this process
// may use, within a batch job's allocation), not COLMAP's "all cores of the
// machine" (its -1).
std::string ColmapThreads(const SfmOptions& o) {
  return std::to_string(o.num_threads > 0 ? o.num_threads : ThreadPool::Global().num_threads());
}

void ExtractFeatures(const ColmapCli& cli, const SfmOptions& o, const fs::path& database, const fs::path& images_dir,
                     size_t num_images, const std::string& threads) {
  std::vector<std::string> extract = {
      "--database_path", database.string(), "--image_path", images_dir.string(),
      "--ImageReader.camera_model", o.camera_model,
      "--ImageReader.single_camera", o.single_camera ? "1" : "0",
      "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", threads,
      "--SiftExtraction.max_image_size", std::to_string(o.max_image_size)};
  if (!o.camera_params.empty()) extract.insert(extract.end(), {"--ImageReader.camera_params", o.camera_params});
  internal::RunWithProgress(cli, "features", "feature_extractor", extract, static_cast<int>(num_images));
}

void MatchFeatures(const ColmapCli& cli, const SfmOptions& o, const fs::path& database, size_t num_images,
                   const std::string& threads) {
  const std::string matcher = ResolveMatcher(o, num_images);
  std::vector<std::string> match = {"--database_path", database.string(), "--SiftMatching.use_gpu", "0",
                                    "--SiftMatching.num_threads", threads};
  if (matcher == "sequential") {
    match.insert(match.end(), {"--SequentialMatching.overlap", std::to_string(o.sequential_overlap)});
  } else if (matcher == "vocab_tree") {
    match.insert(match.end(), {"--VocabTreeMatching.vocab_tree_path", o.vocab_tree.string()});
  }
  log::Info("matching with the {} matcher", matcher);
  internal::RunWithProgress(cli, "matching", matcher + "_matcher", match, 0);
}

// COLMAP's mapper into all_models/<k>/, one folder per model it made. Its
// exit code alone is not the verdict: the models it wrote are (KeepLargestModel).
void MapImages(const ColmapCli& cli, const SfmOptions& o, const fs::path& database, const fs::path& images_dir,
               const fs::path& all_models, size_t num_images, const std::string& threads) {
  fs::create_directories(all_models);
  std::vector<std::string> map = {"--database_path", database.string(), "--image_path", images_dir.string(),
                                  "--output_path", all_models.string(), "--Mapper.num_threads", threads};
  if (o.fix_intrinsics) {
    map.insert(map.end(), {"--Mapper.ba_refine_focal_length", "0", "--Mapper.ba_refine_principal_point", "0",
                           "--Mapper.ba_refine_extra_params", "0"});
  }
  ProgressBar bar("mapping", static_cast<int64_t>(num_images));
  int registered = 0;
  const auto result = cli.Run("mapper", map, [&](const std::string& line) {
    if (line.rfind("Registering image #", 0) == 0) bar.Set(++registered);
    if (line.find("Finding good initial image pair") != std::string::npos) registered = 0;
  });
  bar.Finish();
  if (result.exit_code != 0) log::Warn("colmap mapper exited with code {}", result.exit_code);
}

// The model with the most registered images (then points) moved to `dest`,
// the others dropped, and summarised; ReconstructionError when none registered any.
void KeepLargestModel(const fs::path& all_models, size_t num_images, const fs::path& dest, SfmSummary* summary) {
  fs::path best;
  size_t best_images = 0, best_points = 0;
  for (const auto& entry : fs::directory_iterator(all_models)) {
    if (!entry.is_directory() || !IsModelDirectory(entry.path())) continue;
    ++summary->num_models;
    const Reconstruction rec = ReadReconstruction(entry.path());
    if (rec.images.size() > best_images || (rec.images.size() == best_images && rec.points3D.size() > best_points)) {
      best = entry.path();
      best_images = rec.images.size();
      best_points = rec.points3D.size();
    }
  }
  if (best.empty() || best_images == 0) {
    throw ReconstructionError(fmt::format(
        "COLMAP's mapper registered no images of {} (no initial image pair with enough matches and "
        "baseline); try more overlap between photos, --matcher exhaustive, or a different camera model",
        num_images));
  }
  fs::create_directories(dest.parent_path());
  fs::rename(best, dest);
  fs::remove_all(all_models);
  internal::Summarise(ReadReconstruction(dest), summary);
  if (summary->num_models > 1) log::Warn("the mapper made {} models; keeping the largest", summary->num_models);
  if (summary->num_registered_images < summary->num_input_images) {
    log::Warn("{} of {} images registered", summary->num_registered_images, summary->num_input_images);
  }
}

}  // namespace

void SfmOptions::Check() const {
  const CameraModelId model = CameraModelIdFromName(camera_model);  // throws on unknown names
  if (!camera_params.empty()) {
    const auto params = ParseParams(camera_params);
    if (static_cast<int>(params.size()) != CameraModelNumParams(model)) {
      ThrowInput("--camera-params has {} values; {} needs {} ({})", params.size(), camera_model,
                 CameraModelNumParams(model), CameraModelParamsInfo(model));
    }
  }
  if (fix_intrinsics && camera_params.empty()) {
    ThrowInput("--fix-intrinsics needs --camera-params (the intrinsics to keep fixed)");
  }
  if (max_image_size < 16) ThrowInput("--max-image-size must be at least 16 (got {})", max_image_size);
  if (matcher != "auto" && matcher != "exhaustive" && matcher != "sequential" && matcher != "vocab_tree") {
    ThrowInput("--matcher must be auto, exhaustive, sequential or vocab_tree (got '{}')", matcher);
  }
  if (matcher == "vocab_tree") {
    if (vocab_tree.empty()) ThrowInput("--matcher vocab_tree needs --vocab-tree FILE");
    if (!fs::is_regular_file(vocab_tree)) ThrowInput("vocabulary tree {} does not exist", vocab_tree.string());
  }
  if (sequential_overlap < 1) ThrowInput("--sequential-overlap must be at least 1");
}

nlohmann::json SfmOptions::ToJson() const {
  return {{"camera_model", camera_model},   {"single_camera", single_camera},
          {"camera_params", camera_params}, {"fix_intrinsics", fix_intrinsics},
          {"max_image_size", max_image_size}, {"matcher", matcher},
          {"sequential_overlap", sequential_overlap}, {"vocab_tree", vocab_tree.string()}};
}

SfmSummary SfmSummary::FromJson(const nlohmann::json& j) {
  SfmSummary s;
  s.mode = j.value("mode", "");
  s.num_input_images = j.value("num_input_images", 0);
  s.num_registered_images = j.value("num_registered_images", 0);
  s.num_points3D = j.value("num_points3D", 0);
  s.num_models = j.value("num_models", 0);
  s.mean_reprojection_error_px = j.value("mean_reprojection_error_px", 0.0);
  s.mean_track_length = j.value("mean_track_length", 0.0);
  s.undistorted_by_colmap = j.value("undistorted_by_colmap", false);
  return s;
}

nlohmann::json SfmSummary::ToJson() const {
  return {{"mode", mode},
          {"num_input_images", num_input_images},
          {"num_registered_images", num_registered_images},
          {"num_points3D", num_points3D},
          {"num_models", num_models},
          {"mean_reprojection_error_px", mean_reprojection_error_px},
          {"mean_track_length", mean_track_length},
          {"undistorted_by_colmap", undistorted_by_colmap}};
}

SfmSummary RunSfm(const SfmOptions& options, const fs::path& workspace_dir) {
  options.Check();
  // 1. Validate inputs before the workspace is touched.
  const auto images = ValidateImageFolder(options.images_dir, 2);
  std::vector<fs::path> names;
  for (const auto& im : images) names.push_back(im.relative_path);
  log::Info("{} images in {}", images.size(), options.images_dir.string());
  const ColmapCli cli(options.colmap_binary);
  log::Info("using {}", cli.Version());

  Workspace ws = internal::OpenSfmWorkspace(workspace_dir, options.check, options.force);
  const nlohmann::json inputs = {{"images", FingerprintFiles(options.images_dir, names)}};
  const nlohmann::json flags = options.ToJson();
  StageRun run(ws, "sfm");
  SfmSummary summary;
  if (internal::RecordedUpToDate(ws, run, inputs, flags, options.force, options.check, &summary)) return summary;
  summary.mode = "sfm";
  summary.num_input_images = static_cast<int>(images.size());
  return RecordingFailure(ws, "sfm", [&] {
    // 2. Everything is built in staging and swapped in at the end.
    const Workspace::Staging& staging = run.Staging();
    const fs::path images_dir = staging.Path("images");
    for (const auto& name : names) LinkOrCopyFile(options.images_dir / name, images_dir / name);
    const fs::path colmap_dir = staging.Path("colmap");
    fs::create_directories(colmap_dir);
    const fs::path database = staging.Path(layout::kColmapDatabase);
    const std::string threads = ColmapThreads(options);
    ExtractFeatures(cli, options, database, images_dir, images.size(), threads);
    MatchFeatures(cli, options, database, images.size(), threads);
    const fs::path all_models = colmap_dir / "mapper";
    MapImages(cli, options, database, images_dir, all_models, images.size(), threads);
    // 3. Keep the largest model.
    KeepLargestModel(all_models, images.size(), colmap_dir / "sparse" / "0", &summary);
    internal::UndistortWithColmap(cli, images_dir, colmap_dir / "sparse" / "0", colmap_dir / "undistorted",
                                  options.max_image_size, summary.num_registered_images);
    summary.undistorted_by_colmap = true;

    internal::CommitSfm(run, flags, inputs, &summary);
    return summary;
  });
}

}  // namespace carf::colmap
