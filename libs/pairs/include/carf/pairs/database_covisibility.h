// Fallback covisibility from COLMAP's database.db when no sparse model with
// tracks exists: the verified two-view geometries give, per image pair, the
// number of inlier matches, which stands in for the shared-point count.
//
// Denominator: |P_v| is taken as the image's keypoint count; when the
// database has no keypoints for an image, the largest inlier count of any of
// its pairs is used instead, so scores always stay in [0, 1]. Because every
// detected keypoint counts (not only those matched), database overlaps are
// lower than model overlaps of the same scene; a lower --min-overlap may be
// needed.
//
// Pairs kept: num_inliers > 0 and a configuration other than UNDEFINED (0),
// DEGENERATE (1) or WATERMARK (7) (COLMAP's TwoViewGeometry::ConfigurationType).
#pragma once

#include <filesystem>
#include <vector>

#include "carf/colmap/database.h"
#include "carf/pairs/covisibility_graph.h"

namespace carf::pairs {

struct DatabaseCovisibilityStats {
  size_t num_geometries = 0;           // rows read
  size_t num_rejected_geometries = 0;  // degenerate, watermark, undefined or without inliers
  size_t num_views_without_keypoints = 0;
};

struct DatabaseCovisibility {
  CovisibilityGraph graph;  // source = kDatabase
  DatabaseCovisibilityStats stats;
};

// Pure function over the database's rows (testable without a file).
// num_keypoints[i] belongs to images[i] (0 = unknown). Throws InputError
// when a geometry names an unknown image, or on duplicate image ids.
DatabaseCovisibility CovisibilityFromTwoViewGeometries(
    const std::vector<colmap::DatabaseImage>& images,
    const std::vector<colmap::TwoViewGeometryRecord>& geometries,
    const std::vector<int>& num_keypoints);

// Opens the database read-only and runs the above. Throws InputError when
// it has no images or no usable two-view geometry.
DatabaseCovisibility ComputeDatabaseCovisibility(const std::filesystem::path& database_path);

// True for the configurations accepted above.
bool IsUsableTwoViewConfig(int config);

}  // namespace carf::pairs
