#include "carf/pairs/pair_mining.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"
#include "carf/pairs/mine_pairs_stage.h"

namespace carf::pairs {

void PairMiningOptions::Check() const {
  if (metric == OverlapMetric::kDepth) throw InputError(kDepthMetricUnavailable);
  if (!(std::isfinite(min_overlap) && min_overlap > 0.0 && min_overlap <= 1.0)) {
    ThrowInput("--min-overlap must be in (0, 1], got {}", min_overlap);
  }
  if (max_partners < 0) ThrowInput("--max-partners must be >= 0 (0 = no limit), got {}", max_partners);
}

std::string UnpairedReasonName(UnpairedReason reason) {
  switch (reason) {
    case UnpairedReason::kNoObservations: return "no_observations";
    case UnpairedReason::kNoCovisibleView: return "no_covisible_view";
    case UnpairedReason::kBelowThreshold: return "below_threshold";
    case UnpairedReason::kPartnerLimit: return "partner_limit";
  }
  return "unknown";
}

MinedPairs MinePairs(const CovisibilityGraph& graph, const PairMiningOptions& options) {
  options.Check();
  const size_t n = graph.views.size();
  MinedPairs mined;
  mined.num_covisible_pairs = graph.pairs.size();
  mined.num_partners.assign(n, 0);

  std::vector<uint32_t> num_covisible(n, 0);
  std::vector<uint32_t> num_candidates(n, 0);
  std::vector<double> best_score(n, 0.0);
  std::vector<MinedPair> candidates;
  for (const PairCount& p : graph.pairs) {
    const uint32_t na = graph.views[p.view_a].num_points;
    const uint32_t nb = graph.views[p.view_b].num_points;
    MinedPair m;
    m.view_a = p.view_a;
    m.view_b = p.view_b;
    m.shared = p.shared;
    m.overlap_min = OverlapMin(p.shared, na, nb);
    m.jaccard = Jaccard(p.shared, na, nb);
    m.score = options.metric == OverlapMetric::kJaccard ? m.jaccard : m.overlap_min;
    ++num_covisible[p.view_a];
    ++num_covisible[p.view_b];
    best_score[p.view_a] = std::max(best_score[p.view_a], m.score);
    best_score[p.view_b] = std::max(best_score[p.view_b], m.score);
    if (m.score >= options.min_overlap) {
      ++num_candidates[p.view_a];
      ++num_candidates[p.view_b];
      candidates.push_back(m);
    }
  }
  mined.num_candidate_pairs = candidates.size();

  if (options.max_partners == 0) {
    mined.pairs = std::move(candidates);  // already in (view_a, view_b) order
  } else {
    // Greedy capacity-constrained selection: best pairs first, a pair is
    // taken while both of its views have room.
    std::sort(candidates.begin(), candidates.end(), [](const MinedPair& x, const MinedPair& y) {
      if (x.score != y.score) return x.score > y.score;
      if (x.shared != y.shared) return x.shared > y.shared;
      if (x.view_a != y.view_a) return x.view_a < y.view_a;
      return x.view_b < y.view_b;
    });
    const uint32_t cap = static_cast<uint32_t>(options.max_partners);
    std::vector<uint32_t> taken(n, 0);
    for (const MinedPair& m : candidates) {
      if (taken[m.view_a] < cap && taken[m.view_b] < cap) {
        ++taken[m.view_a];
        ++taken[m.view_b];
        mined.pairs.push_back(m);
      }
    }
    std::sort(mined.pairs.begin(), mined.pairs.end(), [](const MinedPair& x, const MinedPair& y) {
      return x.view_a != y.view_a ? x.view_a < y.view_a : x.view_b < y.view_b;
    });
  }

  for (const MinedPair& m : mined.pairs) {
    ++mined.num_partners[m.view_a];
    ++mined.num_partners[m.view_b];
  }
  for (view_t v = 0; v < n; ++v) {
    if (mined.num_partners[v] > 0) continue;
    UnpairedView u;
    u.view = v;
    u.best_score = best_score[v];
    if (graph.views[v].num_points == 0) {
      u.reason = UnpairedReason::kNoObservations;
    } else if (num_covisible[v] == 0) {
      u.reason = UnpairedReason::kNoCovisibleView;
    } else if (num_candidates[v] == 0) {
      u.reason = UnpairedReason::kBelowThreshold;
    } else {
      u.reason = UnpairedReason::kPartnerLimit;
    }
    mined.unpaired.push_back(u);
  }
  return mined;
}

}  // namespace carf::pairs
