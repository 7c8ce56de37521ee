// carf_sfm: camera poses for a workspace, from photos (COLMAP SfM) or from an
// existing COLMAP project. See docs/cli.md.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "carf/colmap/sfm_stage.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/log.h"

int main(int argc, char** argv) {
  return carf::RunApp("carf_sfm", [&]() -> int {
    CLI::App app{"Camera poses for a CaRF workspace: runs COLMAP on a folder of photos, or imports an "
                 "existing COLMAP project",
                 "carf_sfm"};
    carf::colmap::SfmOptions sfm;
    carf::colmap::ImportOptions import;
    std::string workspace;
    std::string images, colmap_project;
    carf::CommonFlags common;
    auto* images_opt = app.add_option("--images", images, "Folder of input photos (runs SfM)");
    auto* import_opt = app.add_option("--colmap-workspace", colmap_project,
                                      "Existing COLMAP project to import instead of running SfM (a model "
                                      "folder, or a folder with sparse/ and images/)");
    images_opt->excludes(import_opt);
    std::string import_images;
    app.add_option("--colmap-images", import_images,
                   "Image folder of the imported project (default: <colmap-workspace>/images)")
        ->needs(import_opt);
    app.add_option("--workspace,-w", workspace, "CaRF workspace folder (created when missing)")->required();
    app.add_option("--camera-model", sfm.camera_model, "COLMAP camera model for SfM")->capture_default_str();
    app.add_flag("--single-camera", sfm.single_camera, "All photos share one camera (same intrinsics)");
    app.add_option("--camera-params", sfm.camera_params,
                   "Known intrinsics, comma-separated in the model's parameter order");
    app.add_flag("--fix-intrinsics", sfm.fix_intrinsics, "Keep --camera-params fixed during bundle adjustment");
    int max_image_size = 0;
    app.add_option("--max-image-size", max_image_size,
                   "Longest image side for features and undistorted images (SfM default 3200; import "
                   "default: keep)");
    app.add_option("--matcher", sfm.matcher, "auto | exhaustive | sequential | vocab_tree")->capture_default_str();
    app.add_option("--vocab-tree", sfm.vocab_tree, "Vocabulary tree file for --matcher vocab_tree");
    app.add_option("--sequential-overlap", sfm.sequential_overlap, "Neighbours per image for the sequential matcher")
        ->capture_default_str();
    app.add_option("--threads", sfm.num_threads, "COLMAP threads (-1: as every stage, CARF_NUM_THREADS or the CPUs this process may use)")->capture_default_str();
    app.add_option("--colmap", sfm.colmap_binary, "COLMAP executable (default: $CARF_COLMAP or colmap on PATH)");
    bool force = false, check = false;
    app.add_flag("--force", force, "Rerun even when the workspace already holds results for these inputs and flags");
    app.add_flag("--check", check, "Print whether the stage is up to date (exit 0) or would run and why (exit 3); change nothing");
    common.Add(app);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    common.Apply();
    if (images.empty() && colmap_project.empty()) {
      throw carf::InputError("give --images DIR (run SfM) or --colmap-workspace DIR (import)");
    }

    carf::colmap::SfmSummary summary;
    if (!images.empty()) {
      sfm.images_dir = images;
      sfm.force = force;
      sfm.check = check;
      if (max_image_size > 0) sfm.max_image_size = max_image_size;
      summary = carf::colmap::RunSfm(sfm, workspace);
    } else {
      import.colmap_dir = colmap_project;
      import.images_dir = import_images;
      import.force = force;
      import.check = check;
      import.colmap_binary = sfm.colmap_binary;
      if (max_image_size > 0) import.max_image_size = max_image_size;
      summary = carf::colmap::ImportColmapProject(import, workspace);
    }
    fmt::print("{}{}: {}/{} images registered, {} points, mean reprojection error {:.3f} px, {:.1f} s\n",
               summary.mode, summary.up_to_date ? " (up to date)" : "", summary.num_registered_images, summary.num_input_images, summary.num_points3D,
               summary.mean_reprojection_error_px, summary.seconds);
    return 0;
  });
}
