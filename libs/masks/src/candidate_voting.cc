#include "carf/masks/candidate_voting.h"

#include <cmath>

#include "carf/core/error.h"

namespace carf::masks {

void VotingOptions::Check() const {
  if (!(max_area_fraction > 0.0 && max_area_fraction <= 1.0)) {
    ThrowInput("--max-area-fraction must be in (0, 1], got {}", max_area_fraction);
  }
}

VotingResult VoteCandidates(const std::vector<const MaskImage*>& masks, const std::vector<double>& confidences,
                            const VotingOptions& options) {
  CARF_ASSERT(masks.size() == confidences.size());
  VotingResult r;
  const size_t k = masks.size();
  r.scores.assign(k, 0.0);
  r.dropped.assign(k, false);
  if (k == 0) return r;
  if (k == 1) {
    r.chosen = 0;
    r.score = confidences[0];
    r.scores[0] = confidences[0];
    return r;
  }
  std::vector<size_t> kept;
  for (size_t i = 0; i < k; ++i) {
    const double area = MaskAreaFraction(*masks[i]);
    r.dropped[i] = area <= 0.0 || area > options.max_area_fraction;
    if (!r.dropped[i]) kept.push_back(i);
  }
  for (size_t a = 0; a < kept.size(); ++a) {
    for (size_t b = a + 1; b < kept.size(); ++b) {
      const size_t i = kept[a], j = kept[b];
      const double w = MaskIoU(*masks[i], *masks[j]) * confidences[i] * confidences[j];
      r.scores[i] += w;
      r.scores[j] += w;
    }
  }
  for (size_t i : kept) {
    if (r.chosen < 0) {
      r.chosen = static_cast<int>(i);
      continue;
    }
    const size_t c = static_cast<size_t>(r.chosen);
    if (r.scores[i] > r.scores[c] || (r.scores[i] == r.scores[c] && confidences[i] > confidences[c])) {
      r.chosen = static_cast<int>(i);
    }
  }
  if (r.chosen >= 0) r.score = r.scores[static_cast<size_t>(r.chosen)];
  return r;
}

}  // namespace carf::masks
