#include "carf/colmap/reconstruction.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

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

namespace {

// Which 3D point ids exist, asked once per observation (12 million times for
// a 10,000-image model). A binary search over the sorted ids missed the cache
// at nearly every step and took 5 s there; COLMAP's ids are nearly dense, so
// a bitmap over their range (2 million ids: 256 KiB) answers in one load.
// Ids spread too thinly for a bitmap of at most 8 bytes per point fall back to
// the binary search.
class PointIdSet {
 public:
  explicit PointIdSet(const std::map<point3D_t, Point3D>& points) {
    if (points.empty()) return;
    first_ = points.begin()->first;
    const uint64_t span = points.rbegin()->first - first_;
    if (span / 64 < points.size()) {
      bits_.assign(span / 64 + 1, 0);
      for (const auto& [id, point] : points) bits_[(id - first_) >> 6] |= uint64_t{1} << ((id - first_) & 63);
    } else {
      sorted_.reserve(points.size());
      for (const auto& [id, point] : points) sorted_.push_back(id);  // std::map: already sorted
    }
  }

  bool Contains(point3D_t id) const {
    if (!sorted_.empty()) return std::binary_search(sorted_.begin(), sorted_.end(), id);
    if (bits_.empty() || id < first_ || ((id - first_) >> 6) >= bits_.size()) return false;
    return (bits_[(id - first_) >> 6] >> ((id - first_) & 63)) & 1;
  }

 private:
  point3D_t first_ = 0;
  std::vector<uint64_t> bits_;
  std::vector<point3D_t> sorted_;
};

// The number of 2D points of each image, asked once per track element: a
// table indexed by id when the ids are dense enough, else the map.
class ImageSizes {
 public:
  static constexpr size_t kMissing = std::numeric_limits<size_t>::max();

  explicit ImageSizes(const std::map<image_t, Image>& images) : images_(images) {
    if (images.empty()) return;
    first_ = images.begin()->first;
    const uint64_t span = uint64_t{images.rbegin()->first} - first_;
    if (span < 4 * uint64_t{images.size()} + 1024) {
      sizes_.assign(span + 1, kMissing);
      for (const auto& [id, image] : images) sizes_[id - first_] = image.points2D.size();
    }
  }

  // kMissing when the image is not in the model.
  size_t NumPoints2D(image_t id) const {
    if (sizes_.empty()) {
      const auto it = images_.find(id);
      return it == images_.end() ? kMissing : it->second.points2D.size();
    }
    return id < first_ || id - first_ >= sizes_.size() ? kMissing : sizes_[id - first_];
  }

 private:
  const std::map<image_t, Image>& images_;
  image_t first_ = 0;
  std::vector<size_t> sizes_;
};

}  // namespace

void Reconstruction::Check() const {
  for (const auto& [id, camera] : cameras) {
    if (id != camera.camera_id) throw InternalError("camera map key differs from camera_id");
    camera.Check();
  }
  const PointIdSet point_ids(points3D);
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
      if (p.HasPoint3D() && !point_ids.Contains(p.point3D_id)) {
        ThrowInput("image {} ('{}') point {} references 3D point {}, which is not in the model", id,
                   image.name, k, p.point3D_id);
      }
    }
  }
  const ImageSizes image_sizes(images);
  for (const auto& [id, point] : points3D) {
    for (const auto& el : point.track) {
      const size_t num_points2D = image_sizes.NumPoints2D(el.image_id);
      if (num_points2D == ImageSizes::kMissing) {
        ThrowInput("3D point {} is observed by image {}, which is not in the model", id, el.image_id);
      }
      if (el.point2D_idx >= num_points2D) {
        ThrowInput("3D point {} references point {} of image {}, which has only {} points", id,
                   el.point2D_idx, el.image_id, num_points2D);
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
