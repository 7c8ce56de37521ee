// A COLMAP sparse model in memory: cameras, registered images with their 2D
// points, and 3D points with tracks. Pure data plus consistency checks; I/O
// lives in reconstruction_io.h.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "carf/colmap/camera.h"
#include "carf/colmap/types.h"

namespace carf::colmap {

struct Point2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  point3D_t point3D_id = kInvalidPoint3DId;
  bool HasPoint3D() const { return point3D_id != kInvalidPoint3DId; }
};

struct Image {
  image_t image_id = 0;
  camera_t camera_id = 0;
  std::string name;
  // World-to-camera pose: x_cam = cam_from_world_rotation * x_world + cam_from_world_translation.
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();  // unit
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  std::vector<Point2D> points2D;

  Eigen::Vector3d ProjectionCenter() const;  // camera centre in world coordinates
  Eigen::Vector3d ViewingDirection() const;  // +Z of the camera in world coordinates
  int NumPoints3D() const;
};

struct TrackElement {
  image_t image_id = 0;
  point2D_t point2D_idx = 0;
};

struct Point3D {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> rgb = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = -1.0;  // mean reprojection error in px; -1 when unknown
  std::vector<TrackElement> track;
};

class Reconstruction {
 public:
  std::map<camera_t, Camera> cameras;
  std::map<image_t, Image> images;  // registered images only
  std::map<point3D_t, Point3D> points3D;

  size_t NumObservations() const;
  const Image* FindImageByName(const std::string& name) const;

  // Throws InputError naming the first inconsistency: an image whose camera
  // is missing, a 2D point naming a missing 3D point, a track element naming
  // a missing image or an out-of-range 2D point, bad camera parameters.
  void Check() const;

  // Mean reprojection error over all observations of all 3D points (px),
  // computed with the camera models; NaN when there are no observations.
  double MeanReprojectionError() const;
  double MeanTrackLength() const;
};

}  // namespace carf::colmap
