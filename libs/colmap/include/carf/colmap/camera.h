// A camera: model, image size and parameters (parameter order: camera_models.h).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "carf/colmap/camera_models.h"
#include "carf/colmap/types.h"

namespace carf::colmap {

struct Camera {
  camera_t camera_id = 0;
  CameraModelId model_id = CameraModelId::kInvalid;
  uint64_t width = 0;
  uint64_t height = 0;
  std::vector<double> params;

  std::string ModelName() const { return CameraModelName(model_id); }

  // Pixel coordinates (COLMAP convention: pixel centres at +0.5) of a
  // normalised camera point (X/Z, Y/Z).
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& cam) const;
  // Inverse of ImgFromCam (iterative for distorted models).
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& img) const;

  // True for SIMPLE_PINHOLE and PINHOLE (no distortion terms).
  bool IsUndistorted() const;
  // fx, fy, cx, cy of the pinhole part (defined for every model).
  double FocalX() const;
  double FocalY() const;
  double PrincipalX() const;
  double PrincipalY() const;
  Eigen::Matrix3d CalibrationMatrix() const;

  // Throws InputError when the parameter count does not match the model or
  // the size/focal lengths are not positive and finite.
  void Check() const;

  static Camera Pinhole(camera_t id, uint64_t width, uint64_t height, double fx, double fy,
                        double cx, double cy);
};

}  // namespace carf::colmap
