// An object's traits from its Gaussians (refer/object_traits.h), on shapes
// sampled as 3DGS places Gaussians (on the surface), in a frame tilted away
// from the world's axes: the up from the cameras, the height, the volume
// (a cone a third of the cylinder of the same size, against the exact
// volumes), the footprint, the colours by share, and strays ignored.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "carf/refer/object_traits.h"
#include "carf/splat/math/sh.h"

namespace carf::refer {
namespace {

// A camera at `centre` looking at the origin with `up` up on its image.
splat::RasterCamera Camera(const Eigen::Vector3d& centre, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (-centre).normalized();
  const Eigen::Vector3d y = (-(up - up.dot(z) * z)).normalized();  // image y points down
  const Eigen::Vector3d x = y.cross(z);
  splat::RasterCamera c;
  c.width = c.height = 64;
  c.fx = c.fy = 50;
  for (int j = 0; j < 3; ++j) {
    c.cam_from_world_rotation[j] = x[j];
    c.cam_from_world_rotation[3 + j] = y[j];
    c.cam_from_world_rotation[6 + j] = z[j];
  }
  return c;
}

class Shapes {
 public:
  explicit Shapes(const Eigen::Matrix3d& world_from_local) : rot_(world_from_local) { g_.sh_degree = 0; }
  // Points on the surface of a cone (or cylinder) of radius r and height h standing at (x, y).
  void Solid(double x, double y, double r, double h, bool cone, const Eigen::Vector3f& rgb, int n) {
    for (int i = 0; i < n; ++i) {
      const double a = 2 * M_PI * u_(rng_);
      if (u_(rng_) < 0.3) {  // the base (and a cylinder's top)
        const double rr = r * std::sqrt(u_(rng_));
        const double z = cone || u_(rng_) < 0.5 ? 0.0 : h;
        Add({x + rr * std::cos(a), y + rr * std::sin(a), z}, rgb);
      } else {
        const double z = cone ? h * (1 - std::sqrt(u_(rng_))) : h * u_(rng_);  // a cone's side: uniform in area
        const double rr = cone ? r * (1 - z / h) : r;
        Add({x + rr * std::cos(a), y + rr * std::sin(a), z}, rgb);
      }
    }
  }
  void Add(const Eigen::Vector3d& local, const Eigen::Vector3f& rgb) {
    const size_t i = g_.size();
    g_.Resize(i + 1);
    const Eigen::Vector3d p = rot_ * local;
    for (int a = 0; a < 3; ++a) {
      g_.means[3 * i + a] = static_cast<float>(p[a]);
      g_.sh[3 * i + a] = (rgb[a] - 0.5f) / static_cast<float>(splat::sh_constants::kC0);
    }
    g_.logit_opacities[i] = 2.0f;
    selection_.push_back(static_cast<uint32_t>(i));
  }
  std::vector<uint32_t> Take() { return std::exchange(selection_, {}); }
  const splat::GaussianSet& gaussians() const { return g_; }

 private:
  Eigen::Matrix3d rot_;
  splat::GaussianSet g_;
  std::vector<uint32_t> selection_;
  std::mt19937 rng_{3};
  std::uniform_real_distribution<double> u_{0.0, 1.0};
};

TEST(ObjectTraitsTest, HeightVolumeFootprintAndColourOfSurfaceSamples) {
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d up = rot * Eigen::Vector3d::UnitZ();
  std::vector<splat::RasterCamera> cams;
  for (int v = 0; v < 8; ++v) {  // around the table, looking down a little, up on screen the table's normal
    const double a = 2 * M_PI * v / 8;
    cams.push_back(Camera(rot * Eigen::Vector3d(3 * std::cos(a), 3 * std::sin(a), 1.5), up));
  }
  const SceneFrame frame = SceneFrameOf(cams);
  EXPECT_GT(frame.up.dot(up), 0.999);
  EXPECT_NEAR(frame.ground_x.dot(frame.up), 0, 1e-9);
  EXPECT_NEAR(frame.ground_y.dot(frame.ground_x), 0, 1e-9);

  Shapes s(rot);
  s.Solid(1, 0, 0.2, 0.6, /*cone=*/true, {0.8f, 0.1f, 0.1f}, 3000);
  const std::vector<uint32_t> cone = s.Take();
  s.Solid(-1, 0.5, 0.2, 0.6, /*cone=*/false, {0.1f, 0.2f, 0.8f}, 2400);
  s.Solid(-1, 0.5, 0.2, 0.6, /*cone=*/false, {0.9f, 0.9f, 0.9f}, 600);  // white stripes on the blue can
  s.Add({-1, 0.5, 3.0}, {0.1f, 0.2f, 0.8f});                            // strays of the selection
  s.Add({4, 4, 0.3}, {0.1f, 0.2f, 0.8f});
  const std::vector<uint32_t> can = s.Take();
  const text::ObjectTraits tc = ObjectTraitsOf(s.gaussians(), cone, frame);
  const text::ObjectTraits ty = ObjectTraitsOf(s.gaussians(), can, frame);
  ASSERT_TRUE(tc.known && ty.known);
  // Heights: the 5th-95th percentile range along up (a can has 15 % of its samples on each cap).
  EXPECT_NEAR(ty.height, 0.6, 0.02);
  EXPECT_GT(tc.height, 0.35);  // a cone has few samples near its tip
  EXPECT_LT(tc.height, 0.6);
  // Volumes: the cylinder's (0.0754) and a cone's third of it (a little more over the range measured).
  const double cylinder = M_PI * 0.2 * 0.2 * ty.height;
  EXPECT_NEAR(ty.volume / cylinder, 1.0, 0.15);
  EXPECT_GT(tc.volume / ty.volume, 0.2);
  EXPECT_LT(tc.volume / ty.volume, 0.5);
  // Footprints, in the ground plane: the distance between them is the one laid out.
  EXPECT_NEAR((ty.footprint - tc.footprint).norm(), std::hypot(2.0, 0.5), 0.05);
  ASSERT_EQ(tc.colours.size(), 1u);
  EXPECT_EQ(tc.colours[0].first, "red");
  ASSERT_EQ(ty.colours.size(), 2u);
  EXPECT_EQ(ty.colours[0].first, "blue");
  EXPECT_NEAR(ty.colours[0].second, 2402.0 / 3002.0, 1e-6);
  EXPECT_EQ(ty.colours[1].first, "white");
  // A ball on a table, its underside unseen (no Gaussians below a third of
  // its height): its height runs from the table around it, not from its
  // lowest Gaussian.
  Shapes t(rot);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    if (d.z() > -0.33) t.Add(Eigen::Vector3d(0, 0, 0.25) + 0.25 * d, {0.9f, 0.9f, 0.1f});
  }
  const std::vector<uint32_t> ball = t.Take();
  for (int i = 0; i < 3000; ++i) t.Add({1.5 * u(rng), 1.5 * u(rng), 0.0}, {0.5f, 0.5f, 0.5f});
  const text::ObjectTraits tb = ObjectTraitsOf(t.gaussians(), ball, frame);
  EXPECT_NEAR(tb.height, 0.5 * 0.95, 0.03);  // table to the 95th percentile (uniform in height on a sphere)
  EXPECT_EQ(tb.colours[0].first, "yellow");
  t.Take();
  const text::ObjectTraits alone = ObjectTraitsOf(Shapes(rot).gaussians(), {}, frame);
  EXPECT_FALSE(alone.known);
  // Too few Gaussians to say anything.
  EXPECT_FALSE(ObjectTraitsOf(s.gaussians(), {cone[0], cone[1], cone[2]}, frame).known);
  // No cameras: the world's z.
  EXPECT_EQ(SceneFrameOf({}).up, Eigen::Vector3d::UnitZ());
}

}  // namespace
}  // namespace carf::refer
