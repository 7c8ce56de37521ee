// Helpers shared by the SfM and import paths of the sfm stage (internal).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/colmap/colmap_cli.h"
#include "carf/colmap/reconstruction.h"
#include "carf/colmap/sfm_stage.h"
#include "carf/core/stage.h"

namespace carf::colmap::internal {

namespace fs = std::filesystem;

// Runs `colmap <command>` with a progress bar fed from COLMAP's progress lines.
void RunWithProgress(const ColmapCli& cli, const std::string& label, const std::string& command,
                     const std::vector<std::string>& args, int expected_total);

// Runs image_undistorter on `model_dir` into `output_dir` (PINHOLE model in
// output_dir/sparse, images in output_dir/images) and checks the result.
void UndistortWithColmap(const ColmapCli& cli, const fs::path& images_dir, const fs::path& model_dir,
                         const fs::path& output_dir, int max_image_size, int num_images);

// Writes an undistorted copy without resampling, for models whose cameras are
// already SIMPLE_PINHOLE/PINHOLE: cameras become PINHOLE, images are linked.
void WritePinholeCopy(const Reconstruction& rec, const fs::path& images_dir, const fs::path& output_dir);

// True when the workspace's sfm record has these inputs and flags (and not
// `force`); *summary is then the recorded one, marked up_to_date. With
// `check` (--check) it reports that decision instead (StageCheckOutcome).
bool RecordedUpToDate(const Workspace& ws, const StageRun& run, const nlohmann::json& inputs,
                      const nlohmann::json& flags, bool force, bool check, SfmSummary* summary);

// The workspace a stage of this library writes: created when missing; with
// `check`, opened read-only, and a missing one is reported as never run.
Workspace OpenSfmWorkspace(const fs::path& dir, bool check, bool force);

// Swaps the run's staged images/ and colmap/ in and records sfm as done, as
// one commit (StageRun::Commit); summary->seconds becomes the run's.
void CommitSfm(StageRun& run, const nlohmann::json& flags, const nlohmann::json& inputs, SfmSummary* summary);

// Fills the statistics of `summary` from a model.
void Summarise(const Reconstruction& rec, SfmSummary* summary);

}  // namespace carf::colmap::internal
