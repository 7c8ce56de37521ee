#include "carf/colmap/camera.h"

#include <cmath>

#include "carf/core/error.h"

namespace carf::colmap {
namespace {
// Models whose parameter list starts with one focal length f, cx, cy.
bool HasSingleFocal(CameraModelId id) {
  switch (id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
    case CameraModelId::kSimpleRadialFisheye:
    case CameraModelId::kRadialFisheye: return true;
    default: return false;
  }
}
}  // namespace

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& cam) const {
  Eigen::Vector2d img;
  CameraModelImgFromCam(model_id, params.data(), cam.x(), cam.y(), &img.x(), &img.y());
  return img;
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& img) const {
  Eigen::Vector2d cam;
  CameraModelCamFromImg(model_id, params.data(), img.x(), img.y(), &cam.x(), &cam.y());
  return cam;
}

bool Camera::IsUndistorted() const {
  return model_id == CameraModelId::kSimplePinhole || model_id == CameraModelId::kPinhole;
}

double Camera::FocalX() const { return params.at(0); }
double Camera::FocalY() const { return HasSingleFocal(model_id) ? params.at(0) : params.at(1); }
double Camera::PrincipalX() const { return HasSingleFocal(model_id) ? params.at(1) : params.at(2); }
double Camera::PrincipalY() const { return HasSingleFocal(model_id) ? params.at(2) : params.at(3); }

Eigen::Matrix3d Camera::CalibrationMatrix() const {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = FocalX();
  k(1, 1) = FocalY();
  k(0, 2) = PrincipalX();
  k(1, 2) = PrincipalY();
  return k;
}

void Camera::Check() const {
  if (!IsValidCameraModelId(static_cast<int>(model_id))) {
    ThrowInput("camera {} has unknown model id {}", camera_id, static_cast<int>(model_id));
  }
  const int expected = CameraModelNumParams(model_id);
  if (static_cast<int>(params.size()) != expected) {
    ThrowInput("camera {} ({}) has {} parameters, expected {} ({})", camera_id, ModelName(),
               params.size(), expected, CameraModelParamsInfo(model_id));
  }
  if (width == 0 || height == 0) ThrowInput("camera {} has an empty image size", camera_id);
  for (double p : params) {
    if (!std::isfinite(p)) ThrowInput("camera {} has a non-finite parameter", camera_id);
  }
  if (FocalX() <= 0 || FocalY() <= 0) ThrowInput("camera {} has a non-positive focal length", camera_id);
}

Camera Camera::Pinhole(camera_t id, uint64_t width, uint64_t height, double fx, double fy, double cx,
                       double cy) {
  Camera c;
  c.camera_id = id;
  c.model_id = CameraModelId::kPinhole;
  c.width = width;
  c.height = height;
  c.params = {fx, fy, cx, cy};
  return c;
}

}  // namespace carf::colmap
