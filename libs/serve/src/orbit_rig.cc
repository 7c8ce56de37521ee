#include "carf/serve/orbit_rig.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "carf/core/error.h"

namespace carf::serve {

namespace {

Eigen::Matrix3d Rotation(const splat::RasterCamera& c) {
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = c.cam_from_world_rotation[static_cast<size_t>(i * 3 + j)];
  }
  return r;
}

Eigen::Vector3d Centre(const splat::RasterCamera& c) {
  const Eigen::Vector3d t(c.cam_from_world_translation[0], c.cam_from_world_translation[1], c.cam_from_world_translation[2]);
  return -Rotation(c).transpose() * t;
}

}  // namespace

OrbitRig::OrbitRig(const std::vector<splat::RasterCamera>& cameras) {
  if (cameras.empty()) ThrowInput("the orbit needs at least one camera");
  // Least squares: sum_k (I - d_k d_k^T) x = sum_k (I - d_k d_k^T) c_k.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  for (const splat::RasterCamera& c : cameras) {
    const Eigen::Matrix3d r = Rotation(c);
    const Eigen::Vector3d d = r.row(2).transpose().normalized(), o = Centre(c);
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * o;
    up -= r.row(1).transpose();
    mean += o;
  }
  mean /= static_cast<double>(cameras.size());
  // Parallel axes (one camera, or a pure translation) leave a direction free:
  // the point along the first axis at the mean distance of one unit instead.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(a);
  if (svd.singularValues()(2) > 1e-6 * std::max(svd.singularValues()(0), 1e-12)) {
    centre_ = a.ldlt().solve(b);
  } else {
    centre_ = mean + Rotation(cameras.front()).row(2).transpose().normalized();
  }
  up_ = up.norm() > 1e-9 ? up.normalized() : Eigen::Vector3d::UnitZ();
  std::vector<double> distances;
  for (const splat::RasterCamera& c : cameras) distances.push_back((Centre(c) - centre_).norm());
  std::nth_element(distances.begin(), distances.begin() + static_cast<std::ptrdiff_t>(distances.size() / 2), distances.end());
  radius_ = std::max(distances[distances.size() / 2], 1e-6);
  Eigen::Vector3d toward = Centre(cameras.front()) - centre_;
  toward -= toward.dot(up_) * up_;
  if (toward.norm() < 1e-9) toward = up_.unitOrthogonal();
  e1_ = toward.normalized();
  e2_ = up_.cross(e1_);
  focal_per_width_ = cameras.front().fx / cameras.front().width;
}

splat::RasterCamera OrbitRig::Camera(const OrbitPose& pose, int width, int height) const {
  const double az = pose.azimuth_deg * M_PI / 180.0;
  const double el = std::clamp(pose.elevation_deg, -89.0, 89.0) * M_PI / 180.0;
  const double distance = radius_ / std::max(pose.zoom, 1e-6);
  const Eigen::Vector3d eye =
      centre_ + distance * (std::cos(el) * (std::cos(az) * e1_ + std::sin(az) * e2_) + std::sin(el) * up_);
  // COLMAP's camera frame: +Z forward, +Y down, +X right.
  const Eigen::Vector3d z = (centre_ - eye).normalized();
  const Eigen::Vector3d y = (z * z.dot(up_) - up_).normalized();  // down: -up made orthogonal to z
  const Eigen::Vector3d x = y.cross(z);
  splat::RasterCamera c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = focal_per_width_ * width;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  const Eigen::Vector3d t = -r * eye;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) c.cam_from_world_rotation[static_cast<size_t>(i * 3 + j)] = r(i, j);
    c.cam_from_world_translation[static_cast<size_t>(i)] = t(i);
  }
  return c;
}

}  // namespace carf::serve
