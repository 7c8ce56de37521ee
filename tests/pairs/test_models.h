// Crafted sparse models for the pairs tests: consistent COLMAP models built
// from explicit tracks, with a brute-force reference for shared counts.
#pragma once

#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "carf/colmap/reconstruction.h"
#include "carf/pairs/covisibility_graph.h"
#include "carf/pairs/covisibility_index.h"

namespace carf::pairs::testing {

// A model whose images have the given ids (names "view_<id>.png") and whose
// point k has track tracks[k] (image ids; repeats allowed).
inline colmap::Reconstruction MakeModel(const std::vector<colmap::image_t>& image_ids,
                                        const std::vector<std::vector<colmap::image_t>>& tracks) {
  colmap::Reconstruction rec;
  rec.cameras.emplace(1, colmap::Camera::Pinhole(1, 64, 48, 50.0, 50.0, 32.0, 24.0));
  for (const colmap::image_t id : image_ids) {
    colmap::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = fmt::format("view_{}.png", id);
    image.cam_from_world_translation = Eigen::Vector3d(0.0, 0.0, 4.0);
    rec.images.emplace(id, image);
  }
  colmap::point3D_t next_id = 1;
  for (const auto& track : tracks) {
    colmap::Point3D point;
    point.xyz = Eigen::Vector3d(0.01 * static_cast<double>(next_id), 0.0, 0.0);
    point.error = 0.5;
    for (const colmap::image_t id : track) {
      colmap::Image& image = rec.images.at(id);
      colmap::Point2D pt;
      pt.xy = Eigen::Vector2d(10.0 + static_cast<double>(image.points2D.size()), 20.0);
      pt.point3D_id = next_id;
      point.track.push_back({id, static_cast<colmap::point2D_t>(image.points2D.size())});
      image.points2D.push_back(pt);
    }
    rec.points3D.emplace(next_id++, point);
  }
  return rec;
}

// Every pair's shared count by intersecting point sets (the yardstick).
inline std::vector<PairCount> BruteForcePairs(const TrackTable& tracks) {
  std::vector<std::set<size_t>> sets(tracks.num_views);
  for (size_t p = 0; p < tracks.num_points(); ++p) {
    for (uint64_t k = tracks.track_offsets[p]; k < tracks.track_offsets[p + 1]; ++k) {
      sets[tracks.track_views[k]].insert(p);
    }
  }
  std::vector<PairCount> out;
  for (view_t a = 0; a < tracks.num_views; ++a) {
    for (view_t b = a + 1; b < tracks.num_views; ++b) {
      uint32_t shared = 0;
      for (const size_t p : sets[a]) shared += sets[b].count(p);
      if (shared > 0) out.push_back({a, b, shared});
    }
  }
  return out;
}

// The shared count of (a, b) in a graph, 0 when absent.
inline uint32_t SharedOf(const CovisibilityGraph& g, view_t a, view_t b) {
  if (a > b) std::swap(a, b);
  for (const PairCount& p : g.pairs) {
    if (p.view_a == a && p.view_b == b) return p.shared;
  }
  return 0;
}

}  // namespace carf::pairs::testing
