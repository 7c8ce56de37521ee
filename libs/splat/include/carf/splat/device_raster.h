// Rasterization of inputs that already live in CUDA device memory, for
// trainers that keep their tensors on the GPU: no copies per call. Shapes,
// conventions and results are those of RasterizeForward / RasterizeBackward
// (rasterizer.h) with RasterDevice::kCuda; every pointer in `inputs` and
// `output_grads` is a device pointer, and the outputs are device pointers
// into the context's buffers, valid until its next call.
//
// In a build without the CUDA backend, or on a machine without a device,
// every call is an InputError (DeviceRasterAvailable() says which).
#pragma once

#include <cstddef>
#include <string>

#include "carf/splat/rasterizer.h"

namespace carf::splat {

// Whether this build has the CUDA backend and a device is usable.
bool DeviceRasterAvailable();

// The one --device rule of every executable: "cpu"; "cuda" (InputError when
// this build or machine cannot); "auto" the GPU when the rasterizer can use
// one, else the CPU (one log line where a GPU exists that it cannot use;
// under -v, also where a CUDA build finds no GPU).
RasterDevice ResolveRasterDevice(const std::string& flag);

struct DeviceRasterOutput {
  int width = 0, height = 0, channels = 0;
  const float* image = nullptr;  // C x H x W
  const float* depth = nullptr;  // H x W (null unless RasterOptions::render_depth)
  const float* alpha = nullptr;  // H x W
  const int* radii = nullptr;    // N
};

// Null where RasterOptions::channel_grads_only leaves the geometry out.
struct DeviceRasterGradients {
  const float* means = nullptr;            // N x 3
  const float* means2d = nullptr;          // N x 2, pixels
  const float* log_scales = nullptr;       // N x 3
  const float* rotations = nullptr;        // N x 4
  const float* logit_opacities = nullptr;  // N
  const float* channels = nullptr;         // N x K x 3 (SH inputs) or N x C (features)
};

void RasterizeForwardOnDevice(const RasterInputs<float>& inputs, const RasterCamera& camera,
                              const RasterOptions& options, RasterContext<float>* context, DeviceRasterOutput* output);

void RasterizeBackwardOnDevice(const RasterInputs<float>& inputs, const RasterCamera& camera,
                               const RasterOptions& options, const RasterOutputGrads<float>& output_grads,
                               RasterContext<float>* context, DeviceRasterGradients* grads);

// Bytes of device memory the context's buffers hold (0 before its first CUDA call).
size_t DeviceRasterBytes(const RasterContext<float>& context);

}  // namespace carf::splat
