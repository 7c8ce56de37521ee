#include "carf/refer/camera_descriptor.h"

#include <cmath>

#include "carf/core/error.h"

namespace carf::refer {

CameraDescriptor DescribeCamera(const splat::RasterCamera& camera) {
  CameraDescriptor c{};
  for (int i = 0; i < 9; ++i) c[static_cast<size_t>(i)] = camera.cam_from_world_rotation[static_cast<size_t>(i)];
  for (int i = 0; i < 3; ++i) c[static_cast<size_t>(9 + i)] = camera.cam_from_world_translation[static_cast<size_t>(i)];
  c[12] = camera.fx / camera.width;
  c[13] = camera.fy / camera.height;
  c[14] = camera.cx / camera.width;
  c[15] = camera.cy / camera.height;
  return c;
}

CameraStats CameraStats::Of(const std::vector<CameraDescriptor>& cameras) {
  CARF_ASSERT(!cameras.empty());
  CameraStats s;
  const double n = static_cast<double>(cameras.size());
  for (const CameraDescriptor& c : cameras) {
    for (size_t k = 0; k < c.size(); ++k) s.mean[k] += c[k] / n;
  }
  for (size_t k = 0; k < s.scale.size(); ++k) {
    double var = 0;
    for (const CameraDescriptor& c : cameras) var += (c[k] - s.mean[k]) * (c[k] - s.mean[k]) / n;
    const double sd = std::sqrt(var);
    s.scale[k] = sd > 1e-8 ? sd : 1.0;
  }
  return s;
}

CameraDescriptor CameraStats::Standardise(const CameraDescriptor& c) const {
  CameraDescriptor out{};
  for (size_t k = 0; k < c.size(); ++k) out[k] = (c[k] - mean[k]) / scale[k];
  return out;
}

}  // namespace carf::refer
