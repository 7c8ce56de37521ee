#include "carf/eval/mask_metrics.h"

#include "carf/core/error.h"

namespace carf::eval {

double MaskCounts::IoU() const {
  const uint64_t uni = predicted + truth - intersection;
  return uni ? static_cast<double>(intersection) / static_cast<double>(uni) : 0.0;
}

double MaskCounts::Precision() const {
  return predicted ? static_cast<double>(intersection) / static_cast<double>(predicted) : 0.0;
}

double MaskCounts::Recall() const { return truth ? static_cast<double>(intersection) / static_cast<double>(truth) : 0.0; }

MaskCounts CountMasks(const masks::MaskImage& predicted, const masks::MaskImage& truth) {
  if (predicted.width != truth.width || predicted.height != truth.height) {
    ThrowInput("mask sizes differ: {}x{} predicted, {}x{} ground truth", predicted.width, predicted.height,
               truth.width, truth.height);
  }
  MaskCounts c;
  c.pixels = predicted.pixels.size();
  for (size_t i = 0; i < predicted.pixels.size(); ++i) {
    const bool p = predicted.pixels[i] >= masks::kMaskThreshold, t = truth.pixels[i] >= masks::kMaskThreshold;
    c.predicted += p;
    c.truth += t;
    c.intersection += p && t;
  }
  return c;
}

}  // namespace carf::eval
