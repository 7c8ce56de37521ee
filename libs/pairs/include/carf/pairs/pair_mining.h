// Choosing training view pairs from the covisibility graph: a threshold on
// one overlap score and an optional cap on partners per view. Every view that
// ends up without a partner is reported with the reason, never dropped
// silently.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "carf/pairs/covisibility_graph.h"

namespace carf::pairs {

struct PairMiningOptions {
  // Score that ranks and thresholds pairs. kDepth is rejected by Check()
  // until the rasterizer can render depth from pretrained Gaussians.
  OverlapMetric metric = OverlapMetric::kMin;
  // Keep pairs with score >= min_overlap. Must lie in (0, 1].
  double min_overlap = 0.3;
  // At most this many partners per view (0 = no limit). With a limit, pairs
  // are accepted greedily in order of decreasing score (ties: more shared
  // points, then lower view indices) while both views still have room, so no
  // view ever exceeds the cap.
  int max_partners = 0;

  // Throws InputError with a one-line message naming the flag.
  void Check() const;
};

struct MinedPair {
  view_t view_a = 0;  // view_a < view_b
  view_t view_b = 0;
  uint32_t shared = 0;
  double overlap_min = 0.0;
  double jaccard = 0.0;
  double score = 0.0;  // overlap_min or jaccard, per PairMiningOptions::metric
};

enum class UnpairedReason {
  kNoObservations,   // the view observes no point at all
  kNoCovisibleView,  // it observes points, but shares none with another view
  kBelowThreshold,   // it shares points, but no pair reaches min_overlap
  kPartnerLimit,     // it had candidates, all taken by partners' max_partners caps
};
std::string UnpairedReasonName(UnpairedReason reason);  // "no_observations", ...

struct UnpairedView {
  view_t view = 0;
  UnpairedReason reason = UnpairedReason::kNoObservations;
  double best_score = 0.0;  // best score of any pair of this view (0 when none)
};

struct MinedPairs {
  std::vector<MinedPair> pairs;         // kept, sorted by (view_a, view_b)
  std::vector<uint32_t> num_partners;   // per view
  std::vector<UnpairedView> unpaired;   // views with no kept pair, sorted by view
  size_t num_covisible_pairs = 0;       // pairs sharing at least one point
  size_t num_candidate_pairs = 0;       // of those, pairs with score >= min_overlap
};

// Runs options.Check() first.
MinedPairs MinePairs(const CovisibilityGraph& graph, const PairMiningOptions& options);

}  // namespace carf::pairs
