// Pixel counts of a predicted mask against a ground-truth mask, and the
// scores made of them. Both masks are thresholded at masks::kMaskThreshold
// (a pixel is inside when its value is > 127).
#pragma once

#include <cstdint>

#include "carf/masks/mask_image.h"

namespace carf::eval {

struct MaskCounts {
  uint64_t intersection = 0, predicted = 0, truth = 0, pixels = 0;

  // |P ∩ T| / |P ∪ T|; 0 when both are empty (never scored: callers skip empty truth).
  double IoU() const;
  // |P ∩ T| / |P|; 0 when nothing is predicted.
  double Precision() const;
  // |P ∩ T| / |T|; 0 when the truth is empty.
  double Recall() const;
};

// InputError when the sizes differ (the caller names the files).
MaskCounts CountMasks(const masks::MaskImage& predicted, const masks::MaskImage& truth);

}  // namespace carf::eval
