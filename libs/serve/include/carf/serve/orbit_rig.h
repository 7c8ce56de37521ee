// The free camera of carf_serve: an orbit around the point the training
// cameras look at. Centre: the point nearest (least squares) to every
// training camera's optical axis; up: the mean of the cameras' up
// directions (-Y of COLMAP's camera frame); radius: the median distance of
// the cameras to the centre; azimuth 0 and elevation 0 face the first
// camera's direction in the plane orthogonal to up.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "carf/splat/raster_camera.h"

namespace carf::serve {

struct OrbitPose {
  double azimuth_deg = 0, elevation_deg = 20;
  double zoom = 1;  // > 0: the distance is radius / zoom
};

class OrbitRig {
 public:
  // InputError with no camera.
  explicit OrbitRig(const std::vector<splat::RasterCamera>& cameras);

  // The camera at `pose`, width x height pixels, with the first camera's
  // horizontal field of view; elevation clamped to (-89, 89) degrees.
  splat::RasterCamera Camera(const OrbitPose& pose, int width, int height) const;

  const Eigen::Vector3d& centre() const { return centre_; }
  const Eigen::Vector3d& up() const { return up_; }
  double radius() const { return radius_; }

 private:
  Eigen::Vector3d centre_, up_, e1_, e2_;  // e1, e2, up: orthonormal, right-handed
  double radius_ = 1, focal_per_width_ = 1;
};

}  // namespace carf::serve
