// Identifier types of a COLMAP reconstruction (COLMAP's widths: camera and
// image ids are 32-bit, point ids 64-bit).
#pragma once

#include <cstdint>
#include <limits>

namespace carf::colmap {

using camera_t = uint32_t;
using image_t = uint32_t;
using point2D_t = uint32_t;
using point3D_t = uint64_t;

inline constexpr point3D_t kInvalidPoint3DId = std::numeric_limits<point3D_t>::max();

}  // namespace carf::colmap
