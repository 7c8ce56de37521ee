// The paper's cross-view analysis (§5.4) on per-Gaussian logits predicted
// under two cameras: GV-IoU of the top-k Gaussian sets and the Pearson
// correlation of the logits, both over the Gaussians visible in both views.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace carf::eval {

// Indices i with visible_a[i] && visible_b[i], ascending.
std::vector<uint32_t> JointlyVisible(const std::vector<int>& radii_a, const std::vector<int>& radii_b);

// The ceil(fraction * |candidates|) candidates (at least one when any) with
// the largest logits, ties broken by the smaller index; sorted ascending.
std::vector<uint32_t> TopK(const std::vector<float>& logits, const std::vector<uint32_t>& candidates, double fraction);

struct CrossViewScore {
  double gv_iou = 0;   // |S_a ∩ S_b| / |S_a ∪ S_b|
  double pearson = 0;  // 0 when either side is constant over the Gaussians
  size_t visible = 0;  // |V|
};

// InputError on a fraction outside (0, 1] or logits of different lengths.
// With no jointly visible Gaussian, all zero.
CrossViewScore ScoreCrossView(const std::vector<float>& logits_a, const std::vector<float>& logits_b,
                              const std::vector<uint32_t>& visible, double fraction);

double PearsonCorrelation(const std::vector<float>& a, const std::vector<float>& b, const std::vector<uint32_t>& subset);

}  // namespace carf::eval
