// Reading mask image files and writing the workspace's 8-bit PNGs.
//
// Normalisation on read (so every stored mask is 0..255 = confidence):
//   - 8-bit grey, binary {0, 255} or soft 0..255: kept as is;
//   - values only in {0, 1} (numpy-style label masks): scaled to {0, 255};
//   - 16-bit: {0, 1} scaled to {0, 255}, otherwise value / 257;
//   - colour (3 or 4 channels): the maximum over the colour channels (alpha
//     ignored), so any coloured pixel is "object";
//   - lossy formats (JPEG): values other than 0 and 255 are compression
//     artefacts, not confidences; the mask is thresholded at 128 and a
//     warning is returned.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "carf/masks/mask_image.h"

namespace carf::masks {

struct LoadedMask {
  MaskImage mask;
  bool thresholded = false;  // lossy input with intermediate values
};

// Throws InputError naming the file when it is missing, corrupt or not an image.
LoadedMask ReadMaskFile(const std::filesystem::path& path);

// Decodes an in-memory encoded image (for tests and JSON-embedded PNGs);
// `source` names it in errors; `lossy` as for JPEG files.
LoadedMask DecodeMask(const std::vector<uint8_t>& bytes, const std::string& source, bool lossy);

// Encodes as 8-bit greyscale PNG and writes atomically.
void WriteMaskPng(const MaskImage& mask, const std::filesystem::path& path);

// True for extensions whose codec is lossy (jpg, jpeg).
bool IsLossyMaskFormat(const std::filesystem::path& path);

}  // namespace carf::masks
