// COCO segmentations: run-length encodings and polygons, as pycocotools
// (maskApi.c) defines them.
//
// RLE: a mask of height h and width w is flattened in column-major order
// (pixel (x, y) at index x * h + y) and stored as alternating run lengths
// starting with a run of zeros (possibly 0). Two spellings:
//   uncompressed  {"size": [h, w], "counts": [n0, n1, ...]}
//   compressed    {"size": [h, w], "counts": "<string>"}  (rleToString):
//       each count, after the first two replaced by its difference to the
//       count two places before, is written as little-endian 5-bit groups;
//       bit 0x20 marks "more groups follow", the last group's bit 0x10 is the
//       sign, and each group is offset by 48 into printable ASCII.
// Polygons: [[x0, y0, x1, y1, ...], ...] in pixel coordinates whose origin
// is the upper-left image corner (pixel centres at +0.5), filled with
// OpenCV's fillPoly (8 fractional bits), the union of all rings.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/masks/mask_image.h"

namespace carf::masks {

// Run lengths -> mask (255 inside). Throws InputError (prefixed by `source`)
// when the counts do not sum to h * w.
MaskImage DecodeRleCounts(const std::vector<uint64_t>& counts, int height, int width, const std::string& source);
// Mask (>= kMaskThreshold inside) -> run lengths.
std::vector<uint64_t> EncodeRleCounts(const MaskImage& mask);

// Compressed string <-> run lengths. Throws InputError on malformed strings
// (characters outside '0'..'o', truncated groups, negative counts).
std::vector<uint64_t> DecompressRleString(const std::string& s, const std::string& source);
std::string CompressRleCounts(const std::vector<uint64_t>& counts);

// Fills the polygons into a height x width mask.
MaskImage RasterizePolygons(const std::vector<std::vector<double>>& polygons, int height, int width,
                            const std::string& source);

// A COCO "segmentation" value: an RLE object (either spelling) or a polygon
// list. For polygons the size must be given (height, width > 0); for RLE
// the embedded size is used. Throws InputError naming `source`.
MaskImage DecodeCocoSegmentation(const nlohmann::json& segmentation, int height, int width,
                                 const std::string& source);

// The size stored in an RLE segmentation, or {0, 0} for polygons.
std::pair<int, int> CocoSegmentationSize(const nlohmann::json& segmentation);

}  // namespace carf::masks
