// An 8-bit single-channel mask: 0 = background, 255 = object, values in
// between = confidence (soft masks). Row-major, pixel (x, y) at y*width + x.
// A pixel counts as "in the mask" when its value is >= kMaskThreshold.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace carf::masks {

inline constexpr uint8_t kMaskThreshold = 128;

struct MaskImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> pixels;  // width * height

  MaskImage() = default;
  MaskImage(int w, int h, uint8_t value = 0)
      : width(w), height(h), pixels(static_cast<size_t>(w) * static_cast<size_t>(h), value) {}

  uint8_t& at(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
  uint8_t at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
  size_t num_pixels() const { return pixels.size(); }
};

// Pixels >= kMaskThreshold.
size_t MaskArea(const MaskImage& m);
// Area / number of pixels (0 for an empty image).
double MaskAreaFraction(const MaskImage& m);
// Intersection over union of the thresholded masks; 0 when both are empty.
// Sizes must match (InternalError otherwise).
double MaskIoU(const MaskImage& a, const MaskImage& b);

// Nearest-neighbour resize: destination pixel centre (x + 0.5) * src_w / dst_w
// (same for y) picks the source pixel it falls in.
MaskImage ResizeNearest(const MaskImage& src, int width, int height);

}  // namespace carf::masks
