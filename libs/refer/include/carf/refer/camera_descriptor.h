// CAM's camera descriptor (design notes §6): Gamma(K, R, t) =
// [vec(R) (row-major, 9), t (3), fx / W, fy / H, cx / W, cy / H], standardised
// per component with the mean and standard deviation over the training
// cameras (a component that does not vary keeps scale 1), so the camera MLP
// sees values of order one whatever the scene's units.
#pragma once

#include <array>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/refer/field_config.h"
#include "carf/splat/raster_camera.h"

namespace carf::refer {

using CameraDescriptor = std::array<double, kCameraDescriptorSize>;

CameraDescriptor DescribeCamera(const splat::RasterCamera& camera);

struct CameraStats {
  CameraDescriptor mean{};
  CameraDescriptor scale{};  // standard deviation, or 1 where it is below 1e-8

  static CameraStats Of(const std::vector<CameraDescriptor>& cameras);  // InternalError when empty
  CameraDescriptor Standardise(const CameraDescriptor& c) const;
};

}  // namespace carf::refer
