// The pictures of a query's render (carf_query's files, carf_eval's report):
// the mask, the logit heat map and overlays on the photo, as 8-bit OpenCV
// images (BGR); written with carf/core/image_write.h's WritePngAtomic.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "carf/masks/mask_image.h"
#include "carf/refer/field_predictor.h"

namespace carf::refer {

// 0/255 single channel.
cv::Mat MaskToMat(const masks::MaskImage& mask);
// sigmoid(logit) through the JET colour map.
cv::Mat HeatMap(const LogitImage& image);
// The photo (planar 3 x H x W in [0, 1]; empty: black), width x height.
cv::Mat PhotoMat(const std::vector<float>& rgb, int width, int height);
// The photo with the mask's pixels blended half-way towards `tint` (RGB in [0, 1]).
cv::Mat Overlay(const std::vector<float>& rgb, const masks::MaskImage& mask, std::array<float, 3> tint);

// The Gaussians at `indices`, every property copied (--export-ply).
splat::GaussianSet GaussianSubset(const splat::GaussianSet& gaussians, const std::vector<uint32_t>& indices);

}  // namespace carf::refer
