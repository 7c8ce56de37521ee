#include "carf/eval/cross_view.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include "carf/core/error.h"

namespace carf::eval {

std::vector<uint32_t> JointlyVisible(const std::vector<float>& weight_a, const std::vector<float>& weight_b, float min_weight) {
  if (weight_a.size() != weight_b.size()) ThrowInput("weights of different lengths ({} and {})", weight_a.size(), weight_b.size());
  std::vector<uint32_t> out;
  for (size_t i = 0; i < weight_a.size(); ++i) {
    if (weight_a[i] >= min_weight && weight_b[i] >= min_weight) out.push_back(static_cast<uint32_t>(i));
  }
  return out;
}

std::vector<uint32_t> TopK(const std::vector<float>& logits, const std::vector<uint32_t>& candidates, double fraction) {
  if (!(fraction > 0 && fraction <= 1)) ThrowInput("--top-k must be in (0, 1], got {}", fraction);
  if (candidates.empty()) return {};
  const size_t k = std::max<size_t>(1, static_cast<size_t>(std::ceil(fraction * static_cast<double>(candidates.size()) - 1e-9)));
  std::vector<uint32_t> order = candidates;
  auto better = [&](uint32_t a, uint32_t b) { return logits[a] > logits[b] || (logits[a] == logits[b] && a < b); };
  std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k - 1), order.end(), better);
  order.resize(k);
  std::sort(order.begin(), order.end());
  return order;
}

double PearsonCorrelation(const std::vector<float>& a, const std::vector<float>& b, const std::vector<uint32_t>& subset) {
  if (subset.size() < 2) return 0.0;
  double ma = 0, mb = 0;
  for (uint32_t i : subset) {
    ma += a[i];
    mb += b[i];
  }
  ma /= static_cast<double>(subset.size());
  mb /= static_cast<double>(subset.size());
  double sab = 0, saa = 0, sbb = 0;
  for (uint32_t i : subset) {
    const double da = a[i] - ma, db = b[i] - mb;
    sab += da * db;
    saa += da * da;
    sbb += db * db;
  }
  if (saa <= 0 || sbb <= 0) return 0.0;
  return sab / std::sqrt(saa * sbb);
}

CrossViewScore ScoreCrossView(const std::vector<float>& logits_a, const std::vector<float>& logits_b,
                              const std::vector<uint32_t>& visible, double fraction) {
  if (logits_a.size() != logits_b.size()) ThrowInput("logits of different lengths ({} and {})", logits_a.size(), logits_b.size());
  CrossViewScore s;
  s.visible = visible.size();
  const std::vector<uint32_t> ta = TopK(logits_a, visible, fraction), tb = TopK(logits_b, visible, fraction);
  if (ta.empty()) return s;
  std::vector<uint32_t> both;
  std::set_intersection(ta.begin(), ta.end(), tb.begin(), tb.end(), std::back_inserter(both));
  s.gv_iou = static_cast<double>(both.size()) / static_cast<double>(ta.size() + tb.size() - both.size());
  s.pearson = PearsonCorrelation(logits_a, logits_b, visible);
  return s;
}

}  // namespace carf::eval
