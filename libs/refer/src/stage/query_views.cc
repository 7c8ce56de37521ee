#include "carf/refer/query_views.h"

#include <algorithm>
#include <fstream>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/test_split.h"
#include "carf/core/workspace_layout.h"
#include "carf/fitting/training_views.h"
#include "carf/refer/training_data.h"

namespace carf::refer {

const char* ViewChoiceName(ViewChoice choice) {
  switch (choice) {
    case ViewChoice::kTest: return "test";
    case ViewChoice::kTrain: return "train";
    case ViewChoice::kAll: return "all";
  }
  return "?";
}

namespace fs = std::filesystem;

std::vector<QueryView> LoadWorkspaceViews(Workspace& ws, const std::vector<std::string>& names, ViewChoice choice) {
  fitting::ViewLoadOptions vo;
  vo.max_side = 0;
  vo.use_test_views = true;
  vo.test_views = ResolveTestSplit(ws, WorkspaceImageNames(ws), {}, false).test_views;
  const fitting::ViewSet set = fitting::ViewSet::Load(ws.Path(layout::kUndistortedImages),
                                                  ws.Path(layout::kUndistortedModel), vo);
  std::vector<size_t> chosen;
  if (!names.empty()) {
    for (const std::string& want : names) {
      bool found = false;
      for (size_t i = 0; i < set.views().size(); ++i) {
        const std::string& name = set.views()[i].name;
        if (name == want || fs::path(name).replace_extension().string() == want) {
          chosen.push_back(i);
          found = true;
        }
      }
      if (!found) ThrowInput("--views: '{}' is not an image of the workspace", want);
    }
  } else {
    if (choice != ViewChoice::kTrain) chosen = set.TestIndices();
    if (choice != ViewChoice::kTest) {
      const std::vector<size_t> train = set.TrainIndices();
      chosen.insert(chosen.end(), train.begin(), train.end());
      std::sort(chosen.begin(), chosen.end());
    }
    if (chosen.empty()) ThrowInput("the workspace has no {} views; name some with --views", choice == ViewChoice::kTrain ? "training" : "test");
  }
  std::vector<QueryView> out;
  for (size_t i : chosen) {
    QueryView v;
    v.name = set.views()[i].name;
    v.camera = set.views()[i].camera;
    v.rgb = set.Image(i)->rgb;
    out.push_back(std::move(v));
  }
  return out;
}

std::vector<QueryView> LoadCameraFileViews(const fs::path& cameras_txt) {
  const fs::path images_txt = cameras_txt.parent_path() / "images.txt";
  if (!fs::is_regular_file(images_txt)) ThrowInput("{}: cannot read (the images.txt beside --camera)", images_txt.string());
  const auto cameras = colmap::ReadCamerasFile(cameras_txt);
  const auto images = colmap::ReadImagesFile(images_txt);
  std::vector<QueryView> out;
  for (const auto& [id, image] : images) {
    const auto it = cameras.find(image.camera_id);
    if (it == cameras.end()) ThrowInput("{}: image {} names camera {} which is not in {}", images_txt.string(), image.name, image.camera_id, cameras_txt.string());
    QueryView v;
    v.name = image.name;
    try {
      v.camera = splat::RasterCameraFromColmap(it->second, image);
    } catch (const InputError& e) {
      ThrowInput("{}: camera {}: {}", cameras_txt.string(), image.camera_id, e.what());
    }
    out.push_back(std::move(v));
  }
  if (out.empty()) ThrowInput("{}: no image", images_txt.string());
  return out;
}

}  // namespace carf::refer
