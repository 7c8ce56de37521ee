#include "carf/pairs/database_covisibility.h"

#include <algorithm>
#include <unordered_map>
#include <utility>

#include "carf/core/error.h"

namespace carf::pairs {

bool IsUsableTwoViewConfig(int config) {
  // COLMAP: UNDEFINED = 0, DEGENERATE = 1, ..., WATERMARK = 7.
  return config != 0 && config != 1 && config != 7;
}

DatabaseCovisibility CovisibilityFromTwoViewGeometries(
    const std::vector<colmap::DatabaseImage>& images,
    const std::vector<colmap::TwoViewGeometryRecord>& geometries,
    const std::vector<int>& num_keypoints) {
  CARF_ASSERT(num_keypoints.size() == images.size());
  DatabaseCovisibility result;
  result.graph.source = CovisibilitySource::kDatabase;
  result.stats.num_geometries = geometries.size();

  // Views in image id order.
  std::vector<size_t> order(images.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](size_t x, size_t y) { return images[x].image_id < images[y].image_id; });
  std::unordered_map<colmap::image_t, view_t> view_of;
  view_of.reserve(images.size());
  auto& views = result.graph.views;
  for (const size_t i : order) {
    const colmap::DatabaseImage& image = images[i];
    if (!view_of.emplace(image.image_id, static_cast<view_t>(views.size())).second) {
      ThrowInput("database lists image id {} twice", image.image_id);
    }
    const int kp = std::max(0, num_keypoints[i]);
    if (kp == 0) ++result.stats.num_views_without_keypoints;
    views.push_back({image.image_id, image.name, static_cast<uint32_t>(kp)});
  }

  auto& pairs = result.graph.pairs;
  for (const colmap::TwoViewGeometryRecord& g : geometries) {
    if (g.num_inliers <= 0 || !IsUsableTwoViewConfig(g.config)) {
      ++result.stats.num_rejected_geometries;
      continue;
    }
    const auto a = view_of.find(g.image_id1);
    const auto b = view_of.find(g.image_id2);
    if (a == view_of.end() || b == view_of.end()) {
      ThrowInput("two-view geometry ({}, {}) names an image that is not in the database", g.image_id1,
                 g.image_id2);
    }
    if (a->second == b->second) {
      ThrowInput("two-view geometry pairs image {} with itself", g.image_id1);
    }
    const view_t va = std::min(a->second, b->second);
    const view_t vb = std::max(a->second, b->second);
    pairs.push_back({va, vb, static_cast<uint32_t>(g.num_inliers)});
  }
  std::sort(pairs.begin(), pairs.end(), [](const PairCount& x, const PairCount& y) {
    return x.view_a != y.view_a ? x.view_a < y.view_a : x.view_b < y.view_b;
  });
  // A pair listed twice (the table's key forbids it, but be safe): keep the larger count.
  size_t out = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    if (out > 0 && pairs[out - 1].view_a == pairs[i].view_a && pairs[out - 1].view_b == pairs[i].view_b) {
      pairs[out - 1].shared = std::max(pairs[out - 1].shared, pairs[i].shared);
    } else {
      pairs[out++] = pairs[i];
    }
  }
  pairs.resize(out);

  // Denominators never below an inlier count, so scores stay in [0, 1] even
  // when keypoints are unknown.
  for (const PairCount& p : pairs) {
    views[p.view_a].num_points = std::max(views[p.view_a].num_points, p.shared);
    views[p.view_b].num_points = std::max(views[p.view_b].num_points, p.shared);
  }
  return result;
}

DatabaseCovisibility ComputeDatabaseCovisibility(const std::filesystem::path& database_path) {
  const colmap::Database db(database_path, colmap::Database::Mode::kReadOnly);
  const std::vector<colmap::DatabaseImage> images = db.ReadImages();
  if (images.empty()) ThrowInput("database {} has no images", database_path.string());
  const std::vector<colmap::TwoViewGeometryRecord> geometries = db.ReadTwoViewGeometries();
  std::vector<int> keypoints(images.size());
  for (size_t i = 0; i < images.size(); ++i) keypoints[i] = db.NumKeypoints(images[i].image_id);
  DatabaseCovisibility result = CovisibilityFromTwoViewGeometries(images, geometries, keypoints);
  if (result.graph.pairs.empty()) {
    ThrowInput("database {} has no verified two-view geometry with inliers (run matching first)",
               database_path.string());
  }
  return result;
}

}  // namespace carf::pairs
