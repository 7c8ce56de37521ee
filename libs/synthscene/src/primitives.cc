#include "carf/synthscene/primitives.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "carf/synthscene/polynomial.h"

namespace carf::synth {

using Eigen::Vector3d;

double Primitive::Height() const {
  switch (kind) {
    case ShapeKind::kSphere: return 2.0 * dims.x();
    case ShapeKind::kBox: return 2.0 * dims.z();
    case ShapeKind::kCylinder:
    case ShapeKind::kCone: return dims.y();
    case ShapeKind::kTorus: return 2.0 * dims.y();
  }
  return 0.0;
}

double Primitive::FootprintRadius() const {
  switch (kind) {
    case ShapeKind::kSphere:
    case ShapeKind::kCylinder:
    case ShapeKind::kCone: return dims.x();
    case ShapeKind::kBox: return std::hypot(dims.x(), dims.y());
    case ShapeKind::kTorus: return dims.x() + dims.y();
  }
  return 0.0;
}

double Primitive::Volume() const {
  switch (kind) {
    case ShapeKind::kSphere: return 4.0 / 3.0 * M_PI * std::pow(dims.x(), 3);
    case ShapeKind::kBox: return 8.0 * dims.x() * dims.y() * dims.z();
    case ShapeKind::kCylinder: return M_PI * dims.x() * dims.x() * dims.y();
    case ShapeKind::kCone: return M_PI * dims.x() * dims.x() * dims.y() / 3.0;
    case ShapeKind::kTorus: return 2.0 * M_PI * M_PI * dims.x() * dims.y() * dims.y();
  }
  return 0.0;
}

Vector3d Primitive::BoundCentre() const { return base + Vector3d(0, 0, 0.5 * Height()); }

double Primitive::BoundRadius() const {
  const double r = FootprintRadius();
  const double h = 0.5 * Height();
  return std::sqrt(r * r + h * h) * (1.0 + 1e-9) + 1e-9;
}

Vector3d Primitive::LocalDirToWorld(const Vector3d& d) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Vector3d(c * d.x() - s * d.y(), s * d.x() + c * d.y(), d.z());
}

Vector3d Primitive::LocalDirFromWorld(const Vector3d& d) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Vector3d(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
}

Vector3d Primitive::WorldToLocal(const Vector3d& p) const { return LocalDirFromWorld(p - base); }

namespace {

// Keeps the nearest candidate in (t_min, best).
struct Nearest {
  double t;
  Vector3d normal_local = Vector3d::UnitZ();
  bool found = false;
  void Offer(double t_candidate, double t_min, const Vector3d& n) {
    if (t_candidate > t_min && t_candidate < t) {
      t = t_candidate;
      normal_local = n;
      found = true;
    }
  }
};

void IntersectSphere(const Vector3d& o, const Vector3d& d, double r, double t_min, Nearest* best) {
  const Vector3d c(0, 0, r);
  const Vector3d oc = o - c;
  for (double t : SolveQuadratic(1.0, 2.0 * oc.dot(d), oc.squaredNorm() - r * r)) {
    best->Offer(t, t_min, (o + t * d - c) / r);
  }
}

void IntersectBox(const Vector3d& o, const Vector3d& d, const Vector3d& half, double t_min,
                  Nearest* best) {
  const Vector3d c(0, 0, half.z());
  double t_near = -std::numeric_limits<double>::infinity();
  double t_far = std::numeric_limits<double>::infinity();
  int axis_near = -1, axis_far = -1;
  double sign_near = 0.0, sign_far = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double oa = o[a] - c[a];
    if (d[a] == 0.0) {
      if (std::abs(oa) > half[a]) return;
      continue;
    }
    double t0 = (-half[a] - oa) / d[a];
    double t1 = (half[a] - oa) / d[a];
    double s0 = -1.0, s1 = 1.0;  // outward normal sign of the face reached at t0 / t1
    if (t0 > t1) {
      std::swap(t0, t1);
      std::swap(s0, s1);
    }
    if (t0 > t_near) { t_near = t0; axis_near = a; sign_near = s0; }
    if (t1 < t_far) { t_far = t1; axis_far = a; sign_far = s1; }
  }
  if (t_near > t_far) return;
  if (axis_near >= 0) {
    Vector3d n = Vector3d::Zero();
    n[axis_near] = sign_near;
    best->Offer(t_near, t_min, n);
  }
  if (axis_far >= 0 && !(best->found && best->t <= t_far)) {
    Vector3d n = Vector3d::Zero();
    n[axis_far] = sign_far;
    best->Offer(t_far, t_min, n);
  }
}

// A horizontal disc cap at height z with radius r; normal (0, 0, nz).
void IntersectCap(const Vector3d& o, const Vector3d& d, double z, double r, double nz, double t_min,
                  Nearest* best) {
  if (d.z() == 0.0) return;
  const double t = (z - o.z()) / d.z();
  const double x = o.x() + t * d.x(), y = o.y() + t * d.y();
  if (x * x + y * y <= r * r) best->Offer(t, t_min, Vector3d(0, 0, nz));
}

void IntersectCylinder(const Vector3d& o, const Vector3d& d, double r, double h, double t_min,
                       Nearest* best) {
  const double a = d.x() * d.x() + d.y() * d.y();
  const double b = 2.0 * (o.x() * d.x() + o.y() * d.y());
  const double c = o.x() * o.x() + o.y() * o.y() - r * r;
  if (a > 0.0) {
    for (double t : SolveQuadratic(a, b, c)) {
      const Vector3d p = o + t * d;
      if (p.z() >= 0.0 && p.z() <= h) best->Offer(t, t_min, Vector3d(p.x() / r, p.y() / r, 0));
    }
  }
  IntersectCap(o, d, 0.0, r, -1.0, t_min, best);
  IntersectCap(o, d, h, r, 1.0, t_min, best);
}

void IntersectCone(const Vector3d& o, const Vector3d& d, double r, double h, double t_min,
                   Nearest* best) {
  // x^2 + y^2 = k^2 (h - z)^2 with k = r / h, restricted to z in [0, h].
  const double k2 = (r / h) * (r / h);
  const double w = h - o.z();
  const double a = d.x() * d.x() + d.y() * d.y() - k2 * d.z() * d.z();
  const double b = 2.0 * (o.x() * d.x() + o.y() * d.y() + k2 * w * d.z());
  const double c = o.x() * o.x() + o.y() * o.y() - k2 * w * w;
  for (double t : SolveQuadratic(a, b, c)) {
    const Vector3d p = o + t * d;
    if (p.z() >= 0.0 && p.z() <= h) {
      best->Offer(t, t_min, Vector3d(p.x(), p.y(), k2 * (h - p.z())).normalized());
    }
  }
  IntersectCap(o, d, 0.0, r, -1.0, t_min, best);
}

void IntersectTorus(const Vector3d& o_base, const Vector3d& d, double major, double minor,
                    double t_min, double t_max, Nearest* best) {
  const Vector3d o = o_base - Vector3d(0, 0, minor);  // torus centred at the origin
  // Clip the ray to the bounding sphere first; solving the quartic from the
  // entry point keeps its coefficients well scaled for distant cameras.
  const double bound = major + minor;
  const auto span = SolveQuadratic(1.0, 2.0 * o.dot(d), o.squaredNorm() - bound * bound);
  if (span.size() < 2) return;
  const double t0 = std::max(span[0], t_min);
  const double t1 = std::min(span[1], std::min(t_max, best->t));
  if (t1 <= t0) return;
  const Vector3d p = o + t0 * d;
  const double n = p.dot(d);
  const double q = p.squaredNorm() + major * major - minor * minor;
  const double r4 = 4.0 * major * major;
  const double dxy = d.x() * d.x() + d.y() * d.y();
  const double pdxy = p.x() * d.x() + p.y() * d.y();
  const double pxy = p.x() * p.x() + p.y() * p.y();
  const std::vector<double> coeffs = {q * q - r4 * pxy, 4.0 * n * q - 2.0 * r4 * pdxy,
                                      4.0 * n * n + 2.0 * q - r4 * dxy, 4.0 * n, 1.0};
  for (double s : RealRootsInInterval(coeffs, 0.0, t1 - t0)) {
    const double t = t0 + s;
    if (t <= t_min) continue;
    const Vector3d x = o + t * d;
    const double g = x.squaredNorm() + major * major - minor * minor;
    const Vector3d grad(x.x() * (g - 2.0 * major * major), x.y() * (g - 2.0 * major * major), x.z() * g);
    best->Offer(t, t_min, grad.normalized());
    break;  // roots are ascending
  }
}

}  // namespace

PreparedPrimitive::PreparedPrimitive(const Primitive& p)
    : shape(p),
      bound_centre(p.BoundCentre()),
      bound_radius_sq(p.BoundRadius() * p.BoundRadius()),
      cos_yaw(std::cos(p.yaw)),
      sin_yaw(std::sin(p.yaw)) {}

bool Intersect(const PreparedPrimitive& prim, const Ray& ray, double t_min, double t_max, SurfaceHit* hit) {
  // Bounding-sphere rejection (world frame): the sphere is behind the ray or
  // the ray passes beside it.
  const Vector3d oc = ray.origin - prim.bound_centre;
  const double b = oc.dot(ray.direction);
  const double c = oc.squaredNorm() - prim.bound_radius_sq;
  if (c > 0.0 && (b > 0.0 || b * b < c)) return false;

  const double cy = prim.cos_yaw, sy = prim.sin_yaw;
  auto from_world = [&](const Vector3d& d) {
    return Vector3d(cy * d.x() + sy * d.y(), -sy * d.x() + cy * d.y(), d.z());
  };
  const Primitive& shape = prim.shape;
  const Vector3d o = from_world(ray.origin - shape.base);
  const Vector3d d = from_world(ray.direction);
  Nearest best{t_max};
  switch (shape.kind) {
    case ShapeKind::kSphere: IntersectSphere(o, d, shape.dims.x(), t_min, &best); break;
    case ShapeKind::kBox: IntersectBox(o, d, shape.dims, t_min, &best); break;
    case ShapeKind::kCylinder: IntersectCylinder(o, d, shape.dims.x(), shape.dims.y(), t_min, &best); break;
    case ShapeKind::kCone: IntersectCone(o, d, shape.dims.x(), shape.dims.y(), t_min, &best); break;
    case ShapeKind::kTorus: IntersectTorus(o, d, shape.dims.x(), shape.dims.y(), t_min, t_max, &best); break;
  }
  if (!best.found) return false;
  hit->t = best.t;
  hit->point_local = o + best.t * d;
  const Vector3d& n = best.normal_local;
  hit->normal_world = Vector3d(cy * n.x() - sy * n.y(), sy * n.x() + cy * n.y(), n.z()).normalized();
  return true;
}

bool Intersect(const Primitive& prim, const Ray& ray, double t_min, double t_max, SurfaceHit* hit) {
  return Intersect(PreparedPrimitive(prim), ray, t_min, t_max, hit);
}

bool IntersectRoomInterior(const Vector3d& room, const Ray& ray, double* t, int* face,
                           Vector3d* normal_into_room) {
  const Vector3d& o = ray.origin;
  const Vector3d& d = ray.direction;
  const double lo[3] = {-room.x(), -room.y(), 0.0};
  const double hi[3] = {room.x(), room.y(), room.z()};
  for (int a = 0; a < 3; ++a) {
    if (o[a] < lo[a] || o[a] > hi[a]) return false;
  }
  // Face ids per axis and direction sign: {negative, positive}.
  static constexpr int kFaces[3][2] = {{2, 3}, {4, 5}, {0, 1}};
  double best = std::numeric_limits<double>::infinity();
  int best_face = -1;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) continue;
    const double bound = d[a] > 0.0 ? hi[a] : lo[a];
    const double ta = (bound - o[a]) / d[a];
    if (ta < best) {
      best = ta;
      best_face = kFaces[a][d[a] > 0.0 ? 1 : 0];
    }
  }
  if (best_face < 0) return false;
  *t = best;
  *face = best_face;
  Vector3d n = Vector3d::Zero();
  switch (best_face) {
    case 0: n.z() = 1; break;
    case 1: n.z() = -1; break;
    case 2: n.x() = 1; break;
    case 3: n.x() = -1; break;
    case 4: n.y() = 1; break;
    case 5: n.y() = -1; break;
  }
  *normal_into_room = n;
  return true;
}

}  // namespace carf::synth
