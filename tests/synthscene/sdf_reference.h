// Test-only reference geometry: signed distance functions of the synthetic
// primitives and a sphere tracer over them. Written independently of the
// analytic intersection code so each can check the other.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>

namespace carf::synth::testing {

// kind: 0 sphere, 1 box, 2 cylinder, 3 cone, 4 torus (ShapeKind order).
struct RefShape {
  int kind = 0;
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  Eigen::Vector3d dims = Eigen::Vector3d::Zero();
};

inline Eigen::Vector3d ToLocal(const RefShape& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - s.base;
  const double c = std::cos(s.yaw), si = std::sin(s.yaw);
  return {c * q.x() + si * q.y(), -si * q.x() + c * q.y(), q.z()};
}

// Exact (or, for the cone, conservative) distance, negative inside.
inline double Sdf(const RefShape& s, const Eigen::Vector3d& p_world) {
  const Eigen::Vector3d p = ToLocal(s, p_world);
  switch (s.kind) {
    case 0: return (p - Eigen::Vector3d(0, 0, s.dims.x())).norm() - s.dims.x();
    case 1: {
      const Eigen::Vector3d q = (p - Eigen::Vector3d(0, 0, s.dims.z())).cwiseAbs() - s.dims;
      return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    }
    case 2: {
      const double h = 0.5 * s.dims.y();
      const Eigen::Vector2d d(std::hypot(p.x(), p.y()) - s.dims.x(), std::abs(p.z() - h) - h);
      return std::min(std::max(d.x(), d.y()), 0.0) + d.cwiseMax(0.0).norm();
    }
    case 3: {
      // Exact distance to a capped cone in the (radial, z) half plane: the
      // triangle with corners (0, 0), (r, 0), (0, h).
      const double r = s.dims.x(), h = s.dims.y();
      const Eigen::Vector2d q(std::hypot(p.x(), p.y()), p.z());
      auto seg = [](const Eigen::Vector2d& x, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        const Eigen::Vector2d ab = b - a;
        const double t = std::clamp((x - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        return (x - (a + t * ab)).norm();
      };
      const double d = std::min({seg(q, {0, 0}, {r, 0}), seg(q, {r, 0}, {0, h}), seg(q, {0, h}, {0, 0})});
      const bool inside = q.y() >= 0.0 && q.x() <= r * (1.0 - q.y() / h) && q.y() <= h;
      return inside ? -d : d;
    }
    case 4: {
      const Eigen::Vector3d q = p - Eigen::Vector3d(0, 0, s.dims.y());
      return std::hypot(std::hypot(q.x(), q.y()) - s.dims.x(), q.z()) - s.dims.y();
    }
  }
  return 1e9;
}

// Sphere tracing: index of the first shape hit along the ray (unit
// direction) within max_t, or -1; *t_hit gets the distance.
inline int SphereTrace(const std::vector<RefShape>& shapes, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       double max_t, double* t_hit = nullptr) {
  double t = 0.0;
  for (int step = 0; step < 2000 && t < max_t; ++step) {
    const Eigen::Vector3d p = o + t * d;
    double best = 1e9;
    int which = -1;
    for (size_t i = 0; i < shapes.size(); ++i) {
      const double v = Sdf(shapes[i], p);
      if (v < best) {
        best = v;
        which = static_cast<int>(i);
      }
    }
    if (best < 1e-7) {
      if (t_hit) *t_hit = t;
      return which;
    }
    t += std::max(best, 1e-7);
  }
  return -1;
}

}  // namespace carf::synth::testing
