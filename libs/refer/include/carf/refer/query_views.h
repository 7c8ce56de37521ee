// The cameras a field is queried under: views of the workspace (by name, or
// its recorded test or training split) with their photos, or new cameras from
// a COLMAP cameras.txt with the images.txt beside it (no photos).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/core/workspace.h"
#include "carf/splat/raster_camera.h"

namespace carf::refer {

struct QueryView {
  std::string name;
  splat::RasterCamera camera;
  std::vector<float> rgb;  // planar 3 x H x W in [0, 1], empty: no photo
};

enum class ViewChoice { kTest, kTrain, kAll };
const char* ViewChoiceName(ViewChoice choice);  // "test", "train", "all"

// Undistorted views of the workspace. `names` (image names or stems) wins
// when not empty; else the views of `choice` in the recorded split.
// InputError on an unknown name or an empty choice.
std::vector<QueryView> LoadWorkspaceViews(Workspace& ws, const std::vector<std::string>& names, ViewChoice choice);
std::vector<QueryView> LoadCameraFileViews(const std::filesystem::path& cameras_txt);

}  // namespace carf::refer
