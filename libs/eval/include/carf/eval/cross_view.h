// The paper's cross-view analysis (§5.4) on per-Gaussian responses of two
// views: GV-IoU of the top-k Gaussian sets and the Pearson correlation of the
// responses, both over the Gaussians visible in both views. The responses are
// the views' rendered logits taken back onto the Gaussians
// (refer::FieldPredictor::RenderedResponses; docs/eval.md says why).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace carf::eval {

// A Gaussian counts as visible in a view when its compositing weights there sum to at least this
// (a twentieth of a pixel fully covered): occluded and off-screen ones fall below.
inline constexpr float kMinVisibleWeight = 0.05f;

// Indices i with weight_a[i] >= min_weight and weight_b[i] >= min_weight, ascending.
std::vector<uint32_t> JointlyVisible(const std::vector<float>& weight_a, const std::vector<float>& weight_b,
                                     float min_weight = kMinVisibleWeight);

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
