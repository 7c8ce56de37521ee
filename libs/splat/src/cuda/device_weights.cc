// Validation and dispatch of the device-resident captured weights
// (device_weights.h); the kernels are cuda/weights.cu.
#include "carf/splat/device_weights.h"

#include "carf/core/error.h"
#include "carf/splat/device_raster.h"
#if defined(CARF_WITH_CUDA)
#include "cuda/cuda_rasterizer.h"
#endif

namespace carf::splat {
namespace {

void RequireDevice() {
  if (!DeviceRasterAvailable())
    ThrowInput("compositing weights on the GPU: no CUDA backend in this build or no usable device; use --device cpu");
}

void CheckChannels(int channels) {
  if (channels < 1 || channels > kMaxChannels)
    ThrowInput("compositing weights: {} channels; 1..{} are supported", channels, kMaxChannels);
}

void CheckCaptured(const DeviceCompositingWeights& w) {
  if (!w.buffers) throw InternalError("compositing weights on the GPU: nothing captured");
}

}  // namespace

void CaptureCompositingWeightsOnDevice(const RasterContext<float>& context, DeviceCompositingWeights* weights) {
  CARF_ASSERT(weights != nullptr);
  RequireDevice();
  if (context.forward_device != RasterDevice::kCuda || !context.device_state)
    ThrowInput("compositing weights on the GPU: captured from CUDA forward passes only");
#if defined(CARF_WITH_CUDA)
  cuda::CaptureWeightsCuda(context, weights);
#endif
}

void RenderWithWeightsOnDevice(const DeviceCompositingWeights& w, const float* values, int channels, float* image) {
  RequireDevice();
  CheckChannels(channels);
  CheckCaptured(w);
#if defined(CARF_WITH_CUDA)
  cuda::RenderWeightsCuda(w, values, channels, image);
#else
  (void)values;
  (void)image;
#endif
}

void RenderWithWeightsBackwardOnDevice(const DeviceCompositingWeights& w, const float* dimage, int channels,
                                       float* dvalues) {
  RequireDevice();
  CheckChannels(channels);
  CheckCaptured(w);
#if defined(CARF_WITH_CUDA)
  cuda::RenderWeightsBackwardCuda(w, dimage, channels, dvalues);
#else
  (void)dimage;
  (void)dvalues;
#endif
}

size_t DeviceCompositingWeights::bytes() const {
#if defined(CARF_WITH_CUDA)
  return cuda::WeightsBytesCuda(*this);
#else
  return 0;
#endif
}

CompositingWeights DeviceCompositingWeights::ToHost() const {
  CompositingWeights host;
  CheckCaptured(*this);
#if defined(CARF_WITH_CUDA)
  cuda::WeightsToHostCuda(*this, &host);
#endif
  return host;
}

}  // namespace carf::splat
