#include "carf/pairs/covisibility_graph.h"

#include <algorithm>

#include "carf/core/error.h"

namespace carf::pairs {

std::string CovisibilitySourceName(CovisibilitySource source) {
  switch (source) {
    case CovisibilitySource::kSparseModel: return "sparse_model";
    case CovisibilitySource::kDatabase: return "database";
  }
  return "unknown";
}

void CovisibilityGraph::CheckInvariants() const {
  const size_t n = views.size();
  for (size_t i = 0; i < pairs.size(); ++i) {
    const PairCount& p = pairs[i];
    CARF_ASSERT(p.view_a < p.view_b && p.view_b < n);
    CARF_ASSERT(p.shared > 0);
    CARF_ASSERT(p.shared <= std::min(views[p.view_a].num_points, views[p.view_b].num_points));
    if (i > 0) {
      const PairCount& q = pairs[i - 1];
      CARF_ASSERT(q.view_a < p.view_a || (q.view_a == p.view_a && q.view_b < p.view_b));
    }
  }
  for (size_t v = 1; v < n; ++v) CARF_ASSERT(views[v - 1].image_id < views[v].image_id);
}

OverlapMetric ParseOverlapMetric(const std::string& name) {
  if (name == "min") return OverlapMetric::kMin;
  if (name == "jaccard") return OverlapMetric::kJaccard;
  if (name == "depth") return OverlapMetric::kDepth;
  ThrowInput("unknown --metric '{}' (expected min, jaccard or depth)", name);
}

std::string OverlapMetricName(OverlapMetric metric) {
  switch (metric) {
    case OverlapMetric::kMin: return "min";
    case OverlapMetric::kJaccard: return "jaccard";
    case OverlapMetric::kDepth: return "depth";
  }
  return "unknown";
}

}  // namespace carf::pairs
