#include "carf/splat/raster_camera.h"

#include <cmath>
#include <map>

#include <Eigen/Geometry>

#include "carf/colmap/camera.h"
#include "carf/colmap/reconstruction.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"

namespace carf::splat {

void RasterCamera::Check() const {
  if (width <= 0 || height <= 0) ThrowInput("raster camera: image size {}x{} is not positive", width, height);
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    ThrowInput("raster camera: focal lengths ({}, {}) must be positive and finite", fx, fy);
  if (!std::isfinite(cx) || !std::isfinite(cy)) ThrowInput("raster camera: principal point is not finite");
  for (double v : cam_from_world_rotation)
    if (!std::isfinite(v)) ThrowInput("raster camera: rotation is not finite");
  for (double v : cam_from_world_translation)
    if (!std::isfinite(v)) ThrowInput("raster camera: translation is not finite");
}

RasterCamera RasterCameraFromColmap(const colmap::Camera& camera, const colmap::Image& image) {
  if (!camera.IsUndistorted()) {
    ThrowInput("image {}: camera {} is {}, render from the undistorted (PINHOLE) model", image.name,
               camera.camera_id, camera.ModelName());
  }
  RasterCamera rc;
  rc.width = static_cast<int>(camera.width);
  rc.height = static_cast<int>(camera.height);
  rc.fx = camera.FocalX();
  rc.fy = camera.FocalY();
  rc.cx = camera.PrincipalX();
  rc.cy = camera.PrincipalY();
  const Eigen::Matrix3d R = image.cam_from_world_rotation.normalized().toRotationMatrix();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rc.cam_from_world_rotation[i * 3 + j] = R(i, j);
  for (int i = 0; i < 3; ++i) rc.cam_from_world_translation[i] = image.cam_from_world_translation[i];
  rc.Check();
  return rc;
}

NamedCameras WorkspaceCameras(const std::filesystem::path& workspace, const std::vector<std::string>& views) {
  std::filesystem::path model = workspace / "colmap" / "undistorted" / "sparse";
  if (!colmap::IsModelDirectory(model) && colmap::IsModelDirectory(model / "0")) model /= "0";
  if (!colmap::IsModelDirectory(model))
    ThrowInput("{}: no undistorted COLMAP model (run carf_sfm first)", model.string());
  const colmap::Reconstruction rec = colmap::ReadReconstruction(model);
  std::map<std::string, const colmap::Image*> by_name;
  for (const auto& [id, image] : rec.images) by_name[image.name] = &image;
  std::vector<const colmap::Image*> chosen;
  if (views.empty()) {
    for (const auto& [name, image] : by_name) chosen.push_back(image);
  } else {
    for (const std::string& v : views) {
      auto it = by_name.find(v);
      if (it == by_name.end()) ThrowInput("view '{}' is not an image of {}", v, model.string());
      chosen.push_back(it->second);
    }
  }
  NamedCameras out;
  for (const colmap::Image* image : chosen) {
    const std::string stem = std::filesystem::path(image->name).replace_extension().generic_string();
    out.emplace_back(stem, RasterCameraFromColmap(rec.cameras.at(image->camera_id), *image));
  }
  return out;
}

}  // namespace carf::splat
