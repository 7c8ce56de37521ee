#include "carf/synthscene/camera_rig.h"

#include <cmath>

#include "carf/core/error.h"
#include "carf/synthscene/random.h"

namespace carf::synth {

using Eigen::Vector3d;

void CameraRigOptions::Check() const {
  if (num_views < 2 || num_views > 2000) ThrowInput("--views must be in [2, 2000], got {}", num_views);
  if (num_rings < 1 || num_rings > num_views) ThrowInput("--rings must be in [1, views], got {}", num_rings);
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    ThrowInput("image size must be in [16, 8192] pixels, got {}x{}", width, height);
  }
  if (!(fov_x_degrees > 10.0 && fov_x_degrees < 150.0)) ThrowInput("--fov must be in (10, 150) degrees");
  if (!(distance > 0.3 && distance < 2.0)) ThrowInput("camera distance must be in (0.3, 2.0) metres");
  if (!(min_elevation_degrees >= 5.0 && max_elevation_degrees <= 85.0 &&
        min_elevation_degrees <= max_elevation_degrees)) {
    ThrowInput("elevations must satisfy 5 <= min <= max <= 85 degrees");
  }
  if (image_extension != "jpg" && image_extension != "png") ThrowInput("--format must be jpg or png");
}

PinholeIntrinsics MakeIntrinsics(const CameraRigOptions& o) {
  PinholeIntrinsics k;
  k.width = o.width;
  k.height = o.height;
  k.fx = 0.5 * o.width / std::tan(0.5 * o.fov_x_degrees * M_PI / 180.0);
  k.fy = k.fx;
  k.cx = 0.5 * o.width;
  k.cy = 0.5 * o.height;
  return k;
}

View LookAt(const Vector3d& centre, const Vector3d& target, std::string name) {
  const Vector3d forward = (target - centre).normalized();
  const Vector3d right = forward.cross(Vector3d::UnitZ()).normalized();
  const Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = right;
  world_from_cam.col(1) = down;
  world_from_cam.col(2) = forward;
  View v;
  v.name = std::move(name);
  v.cam_from_world_rotation = world_from_cam.transpose();
  v.cam_from_world_translation = -v.cam_from_world_rotation * centre;
  return v;
}

std::vector<View> MakeRingViews(const CameraRigOptions& options, const Scene& scene, uint64_t seed) {
  options.Check();
  Rng rng(HashKeys(seed, 0xCA3E5A));
  std::vector<View> views;
  const double deg = M_PI / 180.0;
  int index = 0;
  for (int ring = 0; ring < options.num_rings; ++ring) {
    const int n = options.num_views / options.num_rings + (ring < options.num_views % options.num_rings ? 1 : 0);
    const double elevation =
        options.num_rings == 1
            ? 0.5 * (options.min_elevation_degrees + options.max_elevation_degrees)
            : options.min_elevation_degrees +
                  (options.max_elevation_degrees - options.min_elevation_degrees) * ring / (options.num_rings - 1);
    const double phase = 2.0 * M_PI * (0.5 * ring) / n;  // stagger the rings
    for (int k = 0; k < n; ++k) {
      const double az = 2.0 * M_PI * k / n + phase + rng.Uniform(-1.0, 1.0) * options.jitter_degrees * deg;
      const double el = (elevation + rng.Uniform(-1.0, 1.0) * options.jitter_degrees) * deg;
      const double dist = options.distance * rng.Uniform(0.96, 1.04);
      const Vector3d target(rng.Uniform(-0.04, 0.04), rng.Uniform(-0.03, 0.03), scene.table.top_height);
      const Vector3d centre =
          target + dist * Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      views.push_back(LookAt(centre, target, fmt::format("view_{:03d}.{}", index, options.image_extension)));
      ++index;
    }
  }
  return views;
}

}  // namespace carf::synth
