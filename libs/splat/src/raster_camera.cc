#include "carf/splat/raster_camera.h"

#include <cmath>

#include <Eigen/Geometry>

#include "carf/colmap/camera.h"
#include "carf/colmap/reconstruction.h"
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

}  // namespace carf::splat
