#include "carf/synthscene/primitives.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carf/synthscene/random.h"
#include "synthscene/sdf_reference.h"

namespace carf::synth {
namespace {

using Eigen::Vector3d;

Primitive RandomPrimitive(ShapeKind kind, Rng& rng) {
  Primitive p;
  p.kind = kind;
  p.base = Vector3d(rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), 0.75);
  p.yaw = rng.Uniform(0.0, 2.0 * M_PI);
  switch (kind) {
    case ShapeKind::kSphere: p.dims = {rng.Uniform(0.03, 0.08), 0, 0}; break;
    case ShapeKind::kBox: p.dims = {rng.Uniform(0.03, 0.08), rng.Uniform(0.03, 0.08), rng.Uniform(0.03, 0.08)}; break;
    case ShapeKind::kCylinder:
    case ShapeKind::kCone: p.dims = {rng.Uniform(0.03, 0.07), rng.Uniform(0.08, 0.16), 0}; break;
    case ShapeKind::kTorus: p.dims = {rng.Uniform(0.04, 0.07), rng.Uniform(0.01, 0.03), 0}; break;
  }
  return p;
}

testing::RefShape Ref(const Primitive& p) { return {static_cast<int>(p.kind), p.base, p.yaw, p.dims}; }

Vector3d SdfGradient(const testing::RefShape& s, const Vector3d& x) {
  const double h = 1e-6;
  Vector3d g;
  for (int a = 0; a < 3; ++a) {
    Vector3d e = Vector3d::Zero();
    e[a] = h;
    g[a] = (testing::Sdf(s, x + e) - testing::Sdf(s, x - e)) / (2 * h);
  }
  return g.normalized();
}

class PrimitiveTest : public ::testing::TestWithParam<int> {};

// Rays from a camera-like distance towards each primitive: the analytic hit
// must lie on the surface of an independently written SDF, its normal must
// match the SDF gradient, and hit/miss and distance must agree with sphere
// tracing of that SDF.
TEST_P(PrimitiveTest, AgreesWithSphereTracedSdf) {
  const ShapeKind kind = static_cast<ShapeKind>(GetParam());
  Rng rng(100 + GetParam());
  int rays = 0, hits = 0, agree = 0, normal_ok = 0;
  for (int shape_i = 0; shape_i < 20; ++shape_i) {
    const Primitive prim = RandomPrimitive(kind, rng);
    const testing::RefShape ref = Ref(prim);
    for (int r = 0; r < 200; ++r) {
      const double az = rng.Uniform(0, 2 * M_PI), el = rng.Uniform(-0.3, 1.3);
      const Vector3d origin = prim.BoundCentre() +
                              1.2 * Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Vector3d aim = prim.BoundCentre() + prim.BoundRadius() * 1.1 *
                                                    Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
      Ray ray{origin, (aim - origin).normalized()};
      SurfaceHit hit;
      const bool analytic = Intersect(prim, ray, 1e-9, 10.0, &hit);
      double t_ref = 0.0;
      const bool traced = testing::SphereTrace({ref}, origin, ray.direction, 10.0, &t_ref) == 0;
      ++rays;
      if (analytic == traced && (!analytic || std::abs(hit.t - t_ref) < 1e-5)) ++agree;
      if (analytic) {
        ++hits;
        const Vector3d p = origin + hit.t * ray.direction;
        EXPECT_LT(std::abs(testing::Sdf(ref, p)), 1e-7) << static_cast<int>(kind);
        EXPECT_LT(hit.normal_world.dot(ray.direction), 1e-9);  // front faces only from outside
        if (hit.normal_world.dot(SdfGradient(ref, p)) > 0.999) ++normal_ok;
      }
    }
  }
  EXPECT_GT(hits, rays / 4);
  // Sphere tracing misses only the most grazing rays.
  EXPECT_GE(agree, rays * 995 / 1000) << agree << " of " << rays;
  // Normals disagree only at edges, where the SDF gradient is ill-defined.
  EXPECT_GE(normal_ok, hits * 98 / 100) << normal_ok << " of " << hits;
}

// The library's signed distance (carf_eval's object of a Gaussian) equals the
// independent reference at points in, on and around each primitive; only
// inside a cone the reference also counts the axis as surface.
TEST_P(PrimitiveTest, SignedDistanceEqualsTheReference) {
  const ShapeKind kind = static_cast<ShapeKind>(GetParam());
  Rng rng(200 + GetParam());
  int inside = 0, points = 0;
  for (int shape_i = 0; shape_i < 20; ++shape_i) {
    const Primitive prim = RandomPrimitive(kind, rng);
    const testing::RefShape ref = Ref(prim);
    for (int i = 0; i < 300; ++i, ++points) {
      const double r = prim.BoundRadius();
      const Vector3d p = prim.BoundCentre() + 1.5 * r * Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
      const double mine = SignedDistance(prim, p), theirs = testing::Sdf(ref, p);
      if (kind == ShapeKind::kCone && theirs < 0) {
        const Vector3d l = prim.WorldToLocal(p);
        EXPECT_NEAR(-std::min(-mine, std::hypot(l.x(), l.y())), theirs, 1e-12);
      } else {
        EXPECT_NEAR(mine, theirs, 1e-12) << static_cast<int>(kind) << " at " << p.transpose();
      }
      inside += mine < 0;
    }
  }
  EXPECT_GT(inside, points / 100);  // both sides were tried (a cone fills ~2 % of the cube)
  EXPECT_LT(inside, points * 19 / 20);
}

INSTANTIATE_TEST_SUITE_P(AllShapes, PrimitiveTest, ::testing::Range(0, 5));

TEST(Primitives, TorusHoleIsEmpty) {
  Primitive torus;
  torus.kind = ShapeKind::kTorus;
  torus.dims = {0.06, 0.02, 0};
  SurfaceHit hit;
  // Straight down through the hole.
  EXPECT_FALSE(Intersect(torus, Ray{Vector3d(0, 0, 1), Vector3d(0, 0, -1)}, 1e-9, 10, &hit));
  // Straight down onto the ring: hits the top at z = 2 * minor.
  ASSERT_TRUE(Intersect(torus, Ray{Vector3d(0.06, 0, 1), Vector3d(0, 0, -1)}, 1e-9, 10, &hit));
  EXPECT_NEAR(hit.t, 1.0 - 0.04, 1e-12);
  EXPECT_NEAR(hit.normal_world.z(), 1.0, 1e-9);
}

TEST(Primitives, RoomInteriorFaces) {
  const Vector3d room(2, 3, 2.5);
  double t = 0;
  int face = -1;
  Vector3d n;
  ASSERT_TRUE(IntersectRoomInterior(room, Ray{Vector3d(0, 0, 1), Vector3d(0, 0, -1)}, &t, &face, &n));
  EXPECT_EQ(face, 0);
  EXPECT_DOUBLE_EQ(t, 1.0);
  ASSERT_TRUE(IntersectRoomInterior(room, Ray{Vector3d(0, 0, 1), Vector3d(0, 1, 0)}, &t, &face, &n));
  EXPECT_EQ(face, 5);
  EXPECT_DOUBLE_EQ(t, 3.0);
  EXPECT_DOUBLE_EQ(n.y(), -1.0);
  EXPECT_FALSE(IntersectRoomInterior(room, Ray{Vector3d(5, 0, 1), Vector3d(-1, 0, 0)}, &t, &face, &n));
}

}  // namespace
}  // namespace carf::synth
