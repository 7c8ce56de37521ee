#include "carf/colmap/reconstruction.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "carf/core/error.h"

namespace carf::colmap {

Eigen::Vector3d Image::ProjectionCenter() const {
  return -(cam_from_world_rotation.conjugate() * cam_from_world_translation);
}

Eigen::Vector3d Image::ViewingDirection() const {
  return cam_from_world_rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

int Image::NumPoints3D() const {
  int n = 0;
  for (const auto& p : points2D) n += p.HasPoint3D() ? 1 : 0;
  return n;
}

size_t Reconstruction::NumObservations() const {
  size_t n = 0;
  for (const auto& [id, p] : points3D) n += p.track.size();
  return n;
}

const Image* Reconstruction::FindImageByName(const std::string& name) const {
  for (const auto& [id, image] : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

void Reconstruction::Check() const {
  for (const auto& [id, camera] : cameras) {
    if (id != camera.camera_id) throw InternalError("camera map key differs from camera_id");
    camera.Check();
  }
  // Point ids in a sorted contiguous array: one binary search per observation
  // is several times faster than map lookups on models with millions of points.
  std::vector<point3D_t> point_ids;
  point_ids.reserve(points3D.size());
  for (const auto& [id, point] : points3D) point_ids.push_back(id);  // std::map: already sorted
  for (const auto& [id, image] : images) {
    if (!cameras.count(image.camera_id)) {
      ThrowInput("image {} ('{}') references camera {}, which is not in the model", id, image.name,
                 image.camera_id);
    }
    if (std::abs(image.cam_from_world_rotation.norm() - 1.0) > 1e-6) {
      ThrowInput("image {} ('{}') has a non-unit rotation quaternion", id, image.name);
    }
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      const auto& p = image.points2D[k];
      if (p.HasPoint3D() && !std::binary_search(point_ids.begin(), point_ids.end(), p.point3D_id)) {
        ThrowInput("image {} ('{}') point {} references 3D point {}, which is not in the model", id,
                   image.name, k, p.point3D_id);
      }
    }
  }
  for (const auto& [id, point] : points3D) {
    for (const auto& el : point.track) {
      auto it = images.find(el.image_id);
      if (it == images.end()) {
        ThrowInput("3D point {} is observed by image {}, which is not in the model", id, el.image_id);
      }
      if (el.point2D_idx >= it->second.points2D.size()) {
        ThrowInput("3D point {} references point {} of image {}, which has only {} points", id,
                   el.point2D_idx, el.image_id, it->second.points2D.size());
      }
    }
  }
}

double Reconstruction::MeanReprojectionError() const {
  double sum = 0.0;
  size_t n = 0;
  for (const auto& [id, point] : points3D) {
    for (const auto& el : point.track) {
      const Image& image = images.at(el.image_id);
      const Camera& camera = cameras.at(image.camera_id);
      const Eigen::Vector3d x = image.cam_from_world_rotation * point.xyz + image.cam_from_world_translation;
      if (x.z() <= 0) continue;
      const Eigen::Vector2d proj = camera.ImgFromCam(x.hnormalized());
      sum += (proj - image.points2D.at(el.point2D_idx).xy).norm();
      ++n;
    }
  }
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double Reconstruction::MeanTrackLength() const {
  return points3D.empty() ? 0.0 : static_cast<double>(NumObservations()) / points3D.size();
}

}  // namespace carf::colmap
