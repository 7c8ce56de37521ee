// Cameras on rings around the table, all looking at the table top.
//
// Conventions are COLMAP's: a view stores the world-to-camera pose
// (x_cam = cam_from_world_rotation * x_world + cam_from_world_translation),
// the camera looks along +Z with +Y down and +X right, and pixel centres are
// at integer + 0.5 (the upper-left pixel's centre is (0.5, 0.5)).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "carf/synthscene/scene.h"

namespace carf::synth {

struct PinholeIntrinsics {
  int width = 320;
  int height = 240;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

struct View {
  std::string name;  // image file name, "view_000.jpg"
  Eigen::Matrix3d cam_from_world_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Centre() const { return -cam_from_world_rotation.transpose() * cam_from_world_translation; }
};

struct CameraRigOptions {
  int num_views = 48;           // split evenly over the rings (the first rings get the remainder)
  int num_rings = 2;
  int width = 320;              // image size in pixels
  int height = 240;
  double fov_x_degrees = 62.0;  // horizontal field of view; fy = fx (square pixels)
  double distance = 1.25;       // camera distance to the look-at point (metres), +-4% jitter
  double min_elevation_degrees = 30.0;  // ring elevations above the table plane, evenly spaced
  double max_elevation_degrees = 52.0;
  double jitter_degrees = 2.0;  // azimuth/elevation jitter per view
  std::string image_extension = "jpg";

  void Check() const;  // throws InputError
};

PinholeIntrinsics MakeIntrinsics(const CameraRigOptions& options);

// The world-to-camera pose of a camera at `centre` looking at `target` with
// world +Z as up (right = forward x up, down = forward x right).
View LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, std::string name);

std::vector<View> MakeRingViews(const CameraRigOptions& options, const Scene& scene, uint64_t seed);

}  // namespace carf::synth
