#include "carf/pairs/synthetic_tracks.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <fmt/format.h>

#include "carf/core/error.h"

namespace carf::pairs {

TrackTable MakeSyntheticTracks(const SyntheticTrackOptions& options) {
  CARF_ASSERT(options.num_images >= 2);
  CARF_ASSERT(options.min_track_length >= 1 && options.min_track_length <= options.max_track_length);
  CARF_ASSERT(static_cast<uint32_t>(options.max_track_length) <= options.num_images);
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<uint32_t> anchor_dist(0, options.num_images - 1);
  std::uniform_int_distribution<int> length_dist(options.min_track_length, options.max_track_length);
  std::uniform_real_distribution<double> unit(0.0, 1.0);

  const uint32_t n = options.num_images;
  TrackTable tracks;
  tracks.num_views = options.num_images;
  const double mean_length = 0.5 * (options.min_track_length + options.max_track_length);
  tracks.track_offsets.reserve(options.num_points + 1);
  tracks.track_views.reserve(static_cast<size_t>(options.num_points * (mean_length + 0.5)));
  std::vector<view_t> track;
  for (uint64_t p = 0; p < options.num_points; ++p) {
    uint32_t v = anchor_dist(rng);
    const int length = length_dist(rng);
    const bool revisit = unit(rng) < options.revisit_fraction;
    track.clear();
    for (int k = 0; k < length; ++k) {
      const uint32_t shift = (revisit && 2 * k >= length) ? n / 2 : 0;
      track.push_back((v + shift) % n);
      v = (v + 1) % n;
      while (unit(rng) < options.skip_probability) v = (v + 1) % n;
    }
    if (options.duplicate_fraction > 0.0 && unit(rng) < options.duplicate_fraction * length) {
      track.push_back(track[static_cast<size_t>(unit(rng) * track.size()) % track.size()]);
    }
    tracks.AddTrack(track);
  }
  return tracks;
}

colmap::Reconstruction MakeReconstructionFromTracks(const TrackTable& tracks) {
  colmap::Reconstruction rec;
  rec.cameras.emplace(1, colmap::Camera::Pinhole(1, 640, 480, 500.0, 500.0, 320.0, 240.0));
  for (uint32_t v = 0; v < tracks.num_views; ++v) {
    colmap::Image image;
    image.image_id = v + 1;
    image.camera_id = 1;
    image.name = fmt::format("img_{:06d}.jpg", v + 1);
    // Cameras along a circle, so that the model is also geometrically plausible.
    const double angle = 2.0 * M_PI * v / tracks.num_views;
    image.cam_from_world_rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(-angle, Eigen::Vector3d::UnitY()));
    image.cam_from_world_translation = Eigen::Vector3d(0.0, 0.0, 5.0);
    rec.images.emplace(image.image_id, std::move(image));
  }
  for (size_t p = 0; p < tracks.num_points(); ++p) {
    colmap::Point3D point;
    point.xyz = Eigen::Vector3d(static_cast<double>(p % 1000), static_cast<double>(p / 1000 % 1000), 1.0);
    point.error = 0.5;
    const colmap::point3D_t point_id = p + 1;
    for (uint64_t k = tracks.track_offsets[p]; k < tracks.track_offsets[p + 1]; ++k) {
      colmap::Image& image = rec.images.at(tracks.track_views[k] + 1);
      colmap::Point2D pt;
      pt.xy = Eigen::Vector2d(100.0 + static_cast<double>(k % 400), 100.0 + static_cast<double>(p % 300));
      pt.point3D_id = point_id;
      point.track.push_back({image.image_id, static_cast<colmap::point2D_t>(image.points2D.size())});
      image.points2D.push_back(pt);
    }
    rec.points3D.emplace(point_id, std::move(point));
  }
  return rec;
}

}  // namespace carf::pairs
