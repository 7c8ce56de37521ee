// Renders of frozen geometry as sparse products (design §5).
//
// While the referring field trains, the Gaussians do not move: every rendered
// channel is the same linear map of the per-Gaussian values,
//   image_c(p) = sum_i w_i(p) v_{i,c},  w_i(p) = alpha_i(p) T_i(p),
// over the Gaussians that pixel p composites (front to back, with the
// rasterizer's alpha, skip and stop rules; no background term). Capturing the
// weights of one forward pass per view turns each later render into a sparse
// product and its backward into the transposed product, with no projection,
// sorting or exponentials. Memory is 8 bytes per (pixel, contributing
// Gaussian) pair (CompositingWeights::bytes()); scripts/bench_raster.sh
// measures both against re-rasterising.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "carf/splat/rasterizer.h"

namespace carf::splat {

// Pixel-major sparse weights: the entries of pixel p = y W + x are
// [offsets[p], offsets[p + 1]), front to back.
struct CompositingWeights {
  int width = 0, height = 0;
  size_t num_gaussians = 0;
  std::vector<uint64_t> offsets;  // H W + 1
  std::vector<uint32_t> ids;      // Gaussian index per entry
  std::vector<float> weights;     // alpha_i T_i per entry

  size_t num_entries() const { return ids.size(); }
  size_t bytes() const {
    return offsets.size() * sizeof(uint64_t) + ids.size() * sizeof(uint32_t) + weights.size() * sizeof(float);
  }
};

// The weights of the forward pass that filled `context` (any channel source;
// its channel values play no part). Pairs and weights are the forward's own:
// rendering the same values with them reproduces the forward's image up to
// float rounding of the products.
void CaptureCompositingWeights(const RasterContext<float>& context, CompositingWeights* weights);

// image (C x H x W, resized) = the weighted sums of values (N x C), 1 <= C <= 32.
void RenderWithWeights(const CompositingWeights& weights, const float* values, int channels,
                       std::vector<float>* image);

// Per-band partial sums of the backward, reused across calls.
struct WeightsBackwardScratch {
  std::vector<float> bands;
};

// dvalues (N x C, resized) = sum over pixels of w dimage (C x H x W). Pixels
// are split into one fixed band per pool thread and the bands are reduced in
// order: results do not depend on scheduling (only on the thread count).
void RenderWithWeightsBackward(const CompositingWeights& weights, const float* dimage, int channels,
                               std::vector<float>* dvalues, WeightsBackwardScratch* scratch);

}  // namespace carf::splat
