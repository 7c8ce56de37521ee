// The images a mask may refer to: the registered images of the workspace's
// undistorted model (colmap/undistorted/sparse), with the camera of each in
// both frames (original: colmap/sparse/0, undistorted). Masks name an image
// by file name ("view_001.jpg") or by its name without extension
// ("view_001"); both resolve here.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "carf/colmap/camera.h"
#include "carf/masks/frame_warp.h"

namespace carf::masks {

struct WorkspaceImage {
  std::string name;  // as in the model, e.g. "view_001.jpg" or "sub/a.png"
  std::string stem;  // name without extension: "view_001", "sub/a"
  colmap::Camera original;     // colmap/sparse/0 (ws/images frame)
  colmap::Camera undistorted;  // colmap/undistorted/sparse (training frame)
};

class WorkspaceImages {
 public:
  // Reads both models below `workspace_root`. InputError when the
  // undistorted model is missing (run carf_sfm first) or an undistorted image
  // has no counterpart in colmap/sparse/0.
  static WorkspaceImages Load(const std::filesystem::path& workspace_root);
  // For tests: the original camera of each image equals its undistorted one
  // when `originals` lacks it.
  static WorkspaceImages FromCameras(std::vector<WorkspaceImage> images);

  const std::vector<WorkspaceImage>& images() const { return images_; }
  // By file name or stem; nullptr when unknown or ambiguous (two images
  // sharing a stem, asked by stem).
  const WorkspaceImage* Find(const std::string& name_or_stem) const;
  // Image names, for error messages ("view_000.jpg, view_001.jpg, ... (40 more)").
  std::string SampleNames(size_t n = 4) const;

  // The warp of one image (cached per camera pair; thread-safe).
  const FrameWarp& Warp(const WorkspaceImage& image) const;

 private:
  std::vector<WorkspaceImage> images_;
  std::map<std::string, size_t> by_name_;
  std::map<std::string, std::vector<size_t>> by_stem_;
  mutable std::shared_ptr<std::mutex> warp_mutex_ = std::make_shared<std::mutex>();
  mutable std::map<std::string, std::shared_ptr<FrameWarp>> warps_;
};

// Name without its last extension ("a/b.c.jpg" -> "a/b.c").
std::string ImageStem(const std::string& name);

}  // namespace carf::masks
