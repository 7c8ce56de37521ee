// Confidence-weighted IoU voting over K candidate masks of one (query, view)
// (design notes §8, the paper's pseudo-mask selection):
//   1. candidates covering more than max_area_fraction of the image are
//      dropped (segmenters' "whole table" or background answers), and so are
//      empty ones;
//   2. score_k = sum over kept j != k of IoU(m_k, m_j) * c_k * c_j;
//   3. the highest score wins; ties go to the higher confidence, then the
//      lower index (so with two kept candidates, whose scores are equal by
//      symmetry, the more confident one wins).
// A single candidate (K = 1) is kept as is, without the area test; its score
// is its confidence. When all K > 1 candidates are dropped there is no mask.
#pragma once

#include <vector>

#include "carf/masks/mask_image.h"

namespace carf::masks {

struct VotingOptions {
  double max_area_fraction = 0.15;  // in (0, 1]; the reference's default
  void Check() const;               // InputError when out of range
};

struct VotingResult {
  int chosen = -1;              // index into the candidates, -1: none kept
  double score = 0.0;           // the chosen candidate's score (its confidence when K = 1)
  std::vector<double> scores;   // per candidate; 0 for dropped ones
  std::vector<bool> dropped;    // area above the cap, or empty
};

// All masks must have the same size; confidences are >= 0.
VotingResult VoteCandidates(const std::vector<const MaskImage*>& masks, const std::vector<double>& confidences,
                            const VotingOptions& options);

}  // namespace carf::masks
