// Writing pictures: planar float RGB (the rasterizer's C x H x W in [0, 1])
// as an 8-bit OpenCV image, PNG encoding, and an atomic PNG writer. One
// definition for every stage that writes renders (pretraining's held-out
// views, carf_render, carf_query, the report, carf_serve).
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

namespace carf {

// 8-bit BGR (OpenCV's order) of a planar 3 x height x width RGB image,
// clamped to [0, 1] and rounded; rgb == nullptr: black.
cv::Mat PlanarRgbToBgr(const float* rgb, int width, int height);

// The image as PNG bytes; Error when encoding fails.
std::string EncodePng(const cv::Mat& image);

// Encodes and writes atomically, parent folders created; Error naming the file.
void WritePngAtomic(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace carf
