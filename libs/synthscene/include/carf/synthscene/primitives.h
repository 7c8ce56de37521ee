// Analytic ray-primitive intersection for the synthetic scenes.
//
// Frames: the world is metric with +Z up. Every primitive has a local frame
// whose origin is the centre of its base (the point that rests on the
// supporting surface), +Z up, rotated by `yaw` (radians, counter-clockwise
// seen from above) about the world +Z axis. In that frame:
//   kSphere    dims = (radius, -, -)               centre (0, 0, radius)
//   kBox       dims = (half_x, half_y, half_z)     centre (0, 0, half_z)
//   kCylinder  dims = (radius, height, -)          axis z in [0, height], both ends capped
//   kCone      dims = (base_radius, height, -)     apex (0, 0, height), base capped
//   kTorus     dims = (major_radius, minor_radius, -)  lying flat, centre (0, 0, minor_radius)
// Rays have unit directions; hits are reported for t in (t_min, t_max) only.
#pragma once

#include <Eigen/Core>

namespace carf::synth {

enum class ShapeKind { kSphere, kBox, kCylinder, kCone, kTorus };

struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit length
};

struct SurfaceHit {
  double t = 0.0;
  Eigen::Vector3d normal_world = Eigen::Vector3d::UnitZ();  // unit, pointing out of the solid
  Eigen::Vector3d point_local = Eigen::Vector3d::Zero();    // hit point in the primitive's frame
};

struct Primitive {
  ShapeKind kind = ShapeKind::kSphere;
  Eigen::Vector3d base = Eigen::Vector3d::Zero();  // world position of the local origin
  double yaw = 0.0;
  Eigen::Vector3d dims = Eigen::Vector3d::Zero();

  // Height of the top above the base.
  double Height() const;
  // A sphere enclosing the primitive (world centre, radius): cheap rejection.
  Eigen::Vector3d BoundCentre() const;
  double BoundRadius() const;
  // Radius of the smallest vertical cylinder around the local z axis that
  // contains the footprint (for placement without overlaps).
  double FootprintRadius() const;
  // Volume of the solid (m^3), for "largest"/"smallest".
  double Volume() const;

  Eigen::Vector3d WorldToLocal(const Eigen::Vector3d& p_world) const;
  Eigen::Vector3d LocalDirToWorld(const Eigen::Vector3d& d_local) const;
  Eigen::Vector3d LocalDirFromWorld(const Eigen::Vector3d& d_world) const;
};

// A primitive with its bounding sphere and yaw rotation precomputed, for
// inner loops that intersect the same primitive millions of times.
struct PreparedPrimitive {
  explicit PreparedPrimitive(const Primitive& p);
  Primitive shape;
  Eigen::Vector3d bound_centre;
  double bound_radius_sq;
  double cos_yaw, sin_yaw;
};

// Nearest intersection with t in (t_min, t_max); false when none.
bool Intersect(const PreparedPrimitive& prim, const Ray& ray, double t_min, double t_max, SurfaceHit* hit);
bool Intersect(const Primitive& prim, const Ray& ray, double t_min, double t_max, SurfaceHit* hit);

// The exact Euclidean signed distance of a world point to the solid: negative
// inside, 0 on the surface, positive outside (metres). Used to give each
// reconstructed Gaussian its object in 3D (carf_eval's 3D selection scores).
double SignedDistance(const Primitive& prim, const Eigen::Vector3d& p_world);

// The inside of an axis-aligned room [-half_x, half_x] x [-half_y, half_y] x
// [0, height] seen from a ray starting inside: where the ray leaves it, and
// which face (0 floor, 1 ceiling, 2 wall -x, 3 wall +x, 4 wall -y, 5 wall +y).
// Returns false when the origin is outside or the direction is zero.
bool IntersectRoomInterior(const Eigen::Vector3d& half_extents_xy_height, const Ray& ray,
                           double* t, int* face, Eigen::Vector3d* normal_into_room);

}  // namespace carf::synth
