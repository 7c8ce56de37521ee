// Import of an existing COLMAP project into a workspace (carf_sfm --colmap-workspace).

#include "carf/colmap/database.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/colmap/sfm_stage.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/image_io.h"
#include "carf/core/log.h"
#include "carf/core/thread_pool.h"
#include "carf/core/workspace_layout.h"
#include "stage_common.h"

namespace carf::colmap {

void ImportOptions::Check() const {
  if (colmap_dir.empty()) ThrowInput("no COLMAP project given");
  if (!fs::is_directory(colmap_dir)) ThrowInput("COLMAP project {} does not exist", colmap_dir.string());
  if (max_image_size != -1 && max_image_size < 16) ThrowInput("--max-image-size must be at least 16");
}

nlohmann::json ImportOptions::ToJson() const {
  return {{"colmap_dir", fs::absolute(colmap_dir).lexically_normal().string()},
          {"images_dir", images_dir.string()},
          {"max_image_size", max_image_size}};
}

fs::path FindModelDirectory(const fs::path& dir) {
  if (IsModelDirectory(dir)) return dir;
  const fs::path sparse = dir / "sparse";
  if (fs::is_directory(sparse)) {
    // Several numbered models (sparse/0, sparse/1, ...): take the one with most images.
    fs::path best;
    size_t best_images = 0;
    for (const auto& entry : fs::directory_iterator(sparse)) {
      if (!entry.is_directory() || !IsModelDirectory(entry.path())) continue;
      const size_t n = ReadReconstruction(entry.path()).images.size();
      if (best.empty() || n > best_images) {
        best = entry.path();
        best_images = n;
      }
    }
    if (!best.empty()) return best;
    if (IsModelDirectory(sparse)) return sparse;
  }
  ThrowInput("no COLMAP model in {} (looked for cameras/images/points3D .bin or .txt in it, in sparse/ and "
             "in sparse/<n>/)",
             dir.string());
}

SfmSummary ImportColmapProject(const ImportOptions& options, const fs::path& workspace_dir) {
  options.Check();
  // 1. Validate everything before the workspace is touched.
  const fs::path model_dir = FindModelDirectory(options.colmap_dir);
  log::Info("importing model {}", model_dir.string());
  const Reconstruction rec = ReadReconstruction(model_dir);  // Check()s camera references
  if (rec.images.empty()) ThrowInput("the model in {} has no registered images", model_dir.string());
  const fs::path images_dir = options.images_dir.empty() ? options.colmap_dir / "images" : options.images_dir;
  if (!fs::is_directory(images_dir)) {
    ThrowInput("image folder {} does not exist (give it with --colmap-images)", images_dir.string());
  }
  std::vector<const Image*> images;
  for (const auto& [id, image] : rec.images) images.push_back(&image);
  ThreadPool::Global().ParallelFor(0, static_cast<std::ptrdiff_t>(images.size()), [&](std::ptrdiff_t i) {
    const Image& image = *images[i];
    const fs::path path = images_dir / image.name;
    if (!fs::is_regular_file(path)) ThrowInput("image '{}' of the model is missing in {}", image.name, images_dir.string());
    const ImageFileInfo info = ProbeImage(path);
    const Camera& camera = rec.cameras.at(image.camera_id);
    if (static_cast<uint64_t>(info.width) != camera.width || static_cast<uint64_t>(info.height) != camera.height) {
      ThrowInput("image '{}' is {}x{} but its camera {} is {}x{}", image.name, info.width, info.height,
                 camera.camera_id, camera.width, camera.height);
    }
  });
  const fs::path database = options.colmap_dir / "database.db";
  const bool has_database = fs::is_regular_file(database);
  if (has_database) Database(database, Database::Mode::kReadOnly).NumRows("images");  // readable?
  bool distorted = false;
  for (const auto& [id, camera] : rec.cameras) distorted = distorted || !camera.IsUndistorted();
  const bool run_undistorter = distorted || options.max_image_size > 0;
  const ColmapCli cli(options.colmap_binary);
  if (run_undistorter) log::Info("using {}", cli.Version());

  Workspace ws = internal::OpenSfmWorkspace(workspace_dir, options.check, options.force);
  StageRun run(ws, "sfm");
  std::vector<fs::path> names;
  for (const Image* im : images) names.emplace_back(im->name);
  nlohmann::json inputs = {{"images", FingerprintFiles(images_dir, names)}};
  const std::string ext = DetectModelFormat(model_dir) == ModelFormat::kBinary ? ".bin" : ".txt";
  for (const char* f : {"cameras", "images", "points3D"}) {
    inputs[std::string("model_") + f] = FingerprintFile(model_dir / (std::string(f) + ext));
  }

  SfmSummary summary;
  if (internal::RecordedUpToDate(ws, run, inputs, options.ToJson(), options.force, options.check, &summary)) return summary;
  summary.mode = "import";
  summary.num_input_images = static_cast<int>(images.size());
  return RecordingFailure(ws, "sfm", [&] {
    const Workspace::Staging& staging = run.Staging();
    for (const auto& name : names) LinkOrCopyFile(images_dir / name, staging.Path("images") / name);
    const fs::path colmap_dir = staging.Path("colmap");
    WriteReconstruction(rec, colmap_dir / "sparse" / "0", ModelFormat::kBinary);
    if (has_database) LinkOrCopyFile(database, staging.Path(layout::kColmapDatabase));
    if (run_undistorter) {
      internal::UndistortWithColmap(cli, staging.Path("images"), colmap_dir / "sparse" / "0",
                                    colmap_dir / "undistorted", options.max_image_size,
                                    static_cast<int>(images.size()));
      summary.undistorted_by_colmap = true;
    } else {
      internal::WritePinholeCopy(rec, staging.Path("images"), colmap_dir / "undistorted");
    }
    internal::Summarise(rec, &summary);
    internal::CommitSfm(run, options.ToJson(), inputs, &summary);
    return summary;
  });
}

}  // namespace carf::colmap
