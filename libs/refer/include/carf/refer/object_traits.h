// What an unseen referring expression can ask of a trained object, measured
// from the Gaussians of its 3D selection (text/grounded_match.h reads it):
// where it stands on the ground, its height, its size and its colours.
//
// The scene's up is the mean of the training cameras' up directions (their
// image's -y axis in the world; the convention of auto-orienting a capture,
// as Nerfstudio's "up" orientation does): people photograph standing
// objects upright. The ground plane is orthogonal to it.
//   footprint  the per-axis median of the Gaussians' centres in the ground plane
//   height     from what it stands on to its top (the 95th percentile of its
//              centres along up; a selection holds a few strays): the median
//              level of the other Gaussians in a ring around it (1.5 to 3 times
//              its radius, the 90th percentile distance from the footprint),
//              where there are enough of them and they are lower than its own
//              5th percentile, else that percentile. The underside of an
//              object on a table is seen little or not at all, so its own
//              lowest Gaussians say little about where it ends.
//   volume     its centres within that range, in kVolumeSlices slices along
//              up: the sum of each slice's convex-hull area x its thickness
//              (3DGS puts Gaussians on surfaces: a hull fills the object in;
//              slicing keeps a cone a third of its cylinder; centres farther
//              from the footprint than twice its radius, strays, are left out;
//              the slices below the lowest one holding a quarter of the mean
//              count, an underside hardly seen, are taken as wide as it)
//   colours    each Gaussian's base colour (0.5 + C0 x its SH DC term) named
//              by colour_terms.h, weighted by opacity; shares, largest first
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "carf/splat/gaussians.h"
#include "carf/splat/raster_camera.h"
#include "carf/text/grounded_match.h"

namespace carf::refer {

struct SceneFrame {
  Eigen::Vector3d up{0, 0, 1}, ground_x{1, 0, 0}, ground_y{0, 1, 0};  // orthonormal
};
// From the cameras' up directions; the world's z when they cancel (none given, or opposed).
SceneFrame SceneFrameOf(const std::vector<splat::RasterCamera>& cameras);

inline constexpr int kVolumeSlices = 8;

// Traits of the Gaussians `selection` (indices into `gaussians`); unknown
// (known = false) for fewer than 4 Gaussians.
text::ObjectTraits ObjectTraitsOf(const splat::GaussianSet& gaussians, const std::vector<uint32_t>& selection,
                                  const SceneFrame& frame);

}  // namespace carf::refer
