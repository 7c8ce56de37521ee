// The covisibility graph: which views see common scene content, and how much.
//
// A view v has a set P_v (the 3D points it observes, or, from a database, its
// matched features). For every unordered pair {a, b} with |P_a ∩ P_b| > 0 the
// graph stores the shared count; the overlap scores are derived from it:
//
//   overlap_min(a, b) = |P_a ∩ P_b| / min(|P_a|, |P_b|)      (default; §9 of the design)
//   jaccard(a, b)     = |P_a ∩ P_b| / |P_a ∪ P_b|
//
// Both are symmetric and lie in [0, 1]; overlap_min is 1 when one view's
// points are a subset of the other's (a close-up inside a wide shot), which is
// what pairing for cross-view supervision wants; Jaccard also penalises the
// size difference.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "carf/colmap/types.h"

namespace carf::pairs {

// Dense view index: the position of a view in CovisibilityGraph::views.
using view_t = uint32_t;

struct ViewInfo {
  colmap::image_t image_id = 0;
  std::string name;
  // |P_v|: distinct 3D points observed by the view (sparse model), or the
  // denominator used for database inlier counts (database_covisibility.h).
  uint32_t num_points = 0;
};

// One unordered pair; view_a < view_b, shared > 0.
struct PairCount {
  view_t view_a = 0;
  view_t view_b = 0;
  uint32_t shared = 0;  // |P_a ∩ P_b| (or two-view inliers from a database)

  friend bool operator==(const PairCount& x, const PairCount& y) {
    return x.view_a == y.view_a && x.view_b == y.view_b && x.shared == y.shared;
  }
};

enum class CovisibilitySource {
  kSparseModel,  // point tracks of a sparse model
  kDatabase,     // verified two-view geometries of database.db
};
std::string CovisibilitySourceName(CovisibilitySource source);  // "sparse_model" | "database"

struct CovisibilityGraph {
  CovisibilitySource source = CovisibilitySource::kSparseModel;
  std::vector<ViewInfo> views;   // sorted by image id
  std::vector<PairCount> pairs;  // sorted by (view_a, view_b); each pair once

  // Throws InternalError when pairs are unsorted, duplicated, out of range,
  // or have shared > min(|P_a|, |P_b|).
  void CheckInvariants() const;
};

// Which score ranks and thresholds pairs.
enum class OverlapMetric {
  kMin,      // overlap_min
  kJaccard,  // jaccard
  kDepth,    // geometric: pixels of a landing in b with consistent rendered depth (not available yet)
};

// "min" | "jaccard" | "depth"; anything else throws InputError.
OverlapMetric ParseOverlapMetric(const std::string& name);
std::string OverlapMetricName(OverlapMetric metric);

// 0 when either set is empty.
inline double OverlapMin(uint32_t shared, uint32_t num_a, uint32_t num_b) {
  const uint32_t denom = num_a < num_b ? num_a : num_b;
  return denom == 0 ? 0.0 : static_cast<double>(shared) / static_cast<double>(denom);
}

inline double Jaccard(uint32_t shared, uint32_t num_a, uint32_t num_b) {
  const uint64_t uni = static_cast<uint64_t>(num_a) + num_b - shared;
  return uni == 0 ? 0.0 : static_cast<double>(shared) / static_cast<double>(uni);
}

}  // namespace carf::pairs
