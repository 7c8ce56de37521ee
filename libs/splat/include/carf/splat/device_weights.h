// Captured compositing weights (weight_cache.h) in CUDA device memory: the
// frozen-geometry render as a sparse product on the GPU, for a referring
// field trained there. The same pairs and weights as the CPU capture
// (pixel-major, front to back), plus a Gaussian-major copy that makes the
// backward a gather per Gaussian (no atomics: deterministic).
//
// Pointers passed to the products are device pointers. In a build without
// the CUDA backend or on a machine without a device every call is an
// InputError.
#pragma once

#include <cstddef>
#include <memory>

#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"

namespace carf::splat {

class DeviceCompositingWeights {
 public:
  int width = 0, height = 0;
  size_t num_gaussians = 0, num_entries = 0;

  size_t bytes() const;  // device memory held
  // The pixel-major part in the host format (for tests and the CPU products).
  CompositingWeights ToHost() const;

  struct Buffers;  // cuda/weights.cu
  std::shared_ptr<Buffers> buffers;
};

// The weights of the CUDA forward pass that filled `context` (RasterDevice::kCuda).
void CaptureCompositingWeightsOnDevice(const RasterContext<float>& context, DeviceCompositingWeights* weights);

// image (C x H x W) = the weighted sums of values (N x C), 1 <= C <= 32.
void RenderWithWeightsOnDevice(const DeviceCompositingWeights& weights, const float* values, int channels,
                               float* image);

// dvalues (N x C, every entry written) = sum over pixels of w dimage (C x H x W).
void RenderWithWeightsBackwardOnDevice(const DeviceCompositingWeights& weights, const float* dimage, int channels,
                                       float* dvalues);

}  // namespace carf::splat
