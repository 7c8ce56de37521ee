#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "carf/synthscene/primitives.h"

namespace carf::synth {

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

double DistanceToSegment(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

// A solid of revolution about the local z axis is at the distance of its
// cross-section in the (rho = |xy|, z) half-plane: the nearest surface point
// lies in the same half-plane. `boundary` are the edges of the cross-section
// that are surface (not the axis), `inside` whether (rho, z) is in it.
template <size_t N>
double RevolvedDistance(const Vector2d& q, const Vector2d (&boundary)[N][2], bool inside) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& edge : boundary) d = std::min(d, DistanceToSegment(q, edge[0], edge[1]));
  return inside ? -d : d;
}

double BoxDistance(const Vector3d& p, const Vector3d& half) {
  const Vector3d q = p.cwiseAbs() - half;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

}  // namespace

double SignedDistance(const Primitive& prim, const Vector3d& p_world) {
  const Vector3d p = prim.WorldToLocal(p_world);
  const Vector3d& d = prim.dims;
  const Vector2d q(std::hypot(p.x(), p.y()), p.z());
  switch (prim.kind) {
    case ShapeKind::kSphere: return (p - Vector3d(0, 0, d.x())).norm() - d.x();
    case ShapeKind::kBox: return BoxDistance(p - Vector3d(0, 0, d.z()), d);
    case ShapeKind::kCylinder: {
      const double r = d.x(), h = d.y();
      const Vector2d edges[3][2] = {{{0, 0}, {r, 0}}, {{r, 0}, {r, h}}, {{r, h}, {0, h}}};
      return RevolvedDistance(q, edges, q.x() <= r && q.y() >= 0 && q.y() <= h);
    }
    case ShapeKind::kCone: {
      const double r = d.x(), h = d.y();
      const Vector2d edges[2][2] = {{{0, 0}, {r, 0}}, {{r, 0}, {0, h}}};
      // Inside: above the base and below the slant line rho / r + z / h = 1.
      return RevolvedDistance(q, edges, q.y() >= 0 && q.x() / r + q.y() / h <= 1.0);
    }
    case ShapeKind::kTorus: return Vector2d(q.x() - d.x(), p.z() - d.y()).norm() - d.y();
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace carf::synth
