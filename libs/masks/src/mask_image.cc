#include "carf/masks/mask_image.h"

#include <algorithm>

#include "carf/core/error.h"

namespace carf::masks {

size_t MaskArea(const MaskImage& m) {
  return static_cast<size_t>(
      std::count_if(m.pixels.begin(), m.pixels.end(), [](uint8_t v) { return v >= kMaskThreshold; }));
}

double MaskAreaFraction(const MaskImage& m) {
  return m.pixels.empty() ? 0.0 : static_cast<double>(MaskArea(m)) / static_cast<double>(m.pixels.size());
}

double MaskIoU(const MaskImage& a, const MaskImage& b) {
  CARF_ASSERT(a.width == b.width && a.height == b.height);
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) {
    const bool ia = a.pixels[i] >= kMaskThreshold;
    const bool ib = b.pixels[i] >= kMaskThreshold;
    inter += ia && ib;
    uni += ia || ib;
  }
  return uni == 0 ? 0.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

MaskImage ResizeNearest(const MaskImage& src, int width, int height) {
  CARF_ASSERT(src.width > 0 && src.height > 0 && width > 0 && height > 0);
  MaskImage dst(width, height);
  std::vector<int> sx(width);
  for (int x = 0; x < width; ++x) {
    sx[x] = std::min(src.width - 1, static_cast<int>((x + 0.5) * src.width / width));
  }
  for (int y = 0; y < height; ++y) {
    const int syy = std::min(src.height - 1, static_cast<int>((y + 0.5) * src.height / height));
    for (int x = 0; x < width; ++x) dst.at(x, y) = src.at(sx[x], syy);
  }
  return dst;
}

}  // namespace carf::masks
