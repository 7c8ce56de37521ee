#include "carf/masks/workspace_images.h"

#include <fmt/format.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"

namespace carf::masks {

namespace fs = std::filesystem;

namespace {

std::string CameraKey(const colmap::Camera& c) {
  std::string key = fmt::format("{}:{}x{}", static_cast<int>(c.model_id), c.width, c.height);
  for (double p : c.params) key += fmt::format(":{:.17g}", p);
  return key;
}

}  // namespace

std::string ImageStem(const std::string& name) {
  const fs::path p(name);
  if (!p.has_extension()) return name;
  return (p.parent_path() / p.stem()).generic_string();
}

WorkspaceImages WorkspaceImages::FromCameras(std::vector<WorkspaceImage> images) {
  WorkspaceImages out;
  out.images_ = std::move(images);
  for (size_t i = 0; i < out.images_.size(); ++i) {
    WorkspaceImage& im = out.images_[i];
    if (im.stem.empty()) im.stem = ImageStem(im.name);
    out.by_name_[im.name] = i;
    out.by_stem_[im.stem].push_back(i);
  }
  return out;
}

WorkspaceImages WorkspaceImages::Load(const fs::path& root) {
  const fs::path und_dir = root / "colmap" / "undistorted" / "sparse";
  const fs::path orig_dir = root / "colmap" / "sparse" / "0";
  if (!colmap::IsModelDirectory(und_dir)) {
    ThrowInput("{}: no undistorted model (colmap/undistorted/sparse); run carf_sfm first", root.string());
  }
  const colmap::Reconstruction und = colmap::ReadReconstruction(und_dir);
  colmap::Reconstruction orig;
  const bool have_orig = colmap::IsModelDirectory(orig_dir);
  if (have_orig) orig = colmap::ReadReconstruction(orig_dir);
  std::vector<WorkspaceImage> images;
  for (const auto& [id, im] : und.images) {
    WorkspaceImage w;
    w.name = im.name;
    w.stem = ImageStem(im.name);
    w.undistorted = und.cameras.at(im.camera_id);
    if (have_orig) {
      const colmap::Image* o = orig.FindImageByName(im.name);
      if (!o) {
        ThrowInput("{}: image {} of the undistorted model is missing from colmap/sparse/0", root.string(), im.name);
      }
      w.original = orig.cameras.at(o->camera_id);
    } else {
      w.original = w.undistorted;
    }
    images.push_back(std::move(w));
  }
  if (images.empty()) ThrowInput("{}: the undistorted model has no registered images", und_dir.string());
  return FromCameras(std::move(images));
}

const WorkspaceImage* WorkspaceImages::Find(const std::string& key) const {
  if (const auto it = by_name_.find(key); it != by_name_.end()) return &images_[it->second];
  if (const auto it = by_stem_.find(key); it != by_stem_.end() && it->second.size() == 1) {
    return &images_[it->second.front()];
  }
  return nullptr;
}

std::string WorkspaceImages::SampleNames(size_t n) const {
  std::string out;
  for (size_t i = 0; i < images_.size() && i < n; ++i) out += (i ? ", " : "") + images_[i].name;
  if (images_.size() > n) out += fmt::format(", ... ({} more)", images_.size() - n);
  return out;
}

const FrameWarp& WorkspaceImages::Warp(const WorkspaceImage& image) const {
  const std::string key = CameraKey(image.original) + "|" + CameraKey(image.undistorted);
  std::lock_guard<std::mutex> lock(*warp_mutex_);
  auto& slot = warps_[key];
  if (!slot) slot = std::make_shared<FrameWarp>(image.original, image.undistorted);
  return *slot;
}

}  // namespace carf::masks
