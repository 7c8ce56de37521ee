// Entry points of the CUDA backend (internal), called by rasterizer.cc for
// RasterDevice::kCuda and by the device-resident API (device_raster.h) in
// builds with CUDA. Host-visible: no CUDA headers.
//
// Data flow per call: the inputs are uploaded into the context's device state
// (RasterContext::device_state, allocated once and reused), or used in place
// when they already are device pointers; every stage runs on the device
// (preprocess.cu -> binning.cu -> forward.cu; backward.cu ->
// preprocess_backward.cu); the host API downloads the outputs. A backward
// reuses its forward's device copies of the inputs (the API requires the same
// ones).
#pragma once

#include <cstddef>

#include "carf/splat/device_raster.h"
#include "carf/splat/device_weights.h"
#include "carf/splat/rasterizer.h"

namespace carf::splat::cuda {

// Whether a CUDA device is usable in this process.
bool DeviceUsable();

// on_device: the pointers of `inputs` are device pointers. background: C
// host values. The context's shape fields are rasterizer.cc's (already set).
void ForwardCuda(const RasterInputs<float>& inputs, bool on_device, const RasterOptions& options,
                 const float* background, RasterContext<float>* context, DeviceRasterOutput* output);

// on_device: the inputs' and the output gradients' pointers are device pointers.
void BackwardCuda(const RasterInputs<float>& inputs, bool on_device, const RasterOptions& options,
                  const RasterOutputGrads<float>& output_grads, RasterContext<float>* context,
                  DeviceRasterGradients* grads);

// Copies of the device results into the host API's structures.
void DownloadOutput(const DeviceRasterOutput& device, size_t num_gaussians, RasterOutput<float>* output);
void DownloadGradients(const DeviceRasterGradients& device, const RasterInputs<float>& inputs,
                       RasterGradients<float>* grads);

size_t StateBytes(const RasterContext<float>& context);

// Captured weights (weights.cu); the context holds a CUDA forward pass.
void CaptureWeightsCuda(const RasterContext<float>& context, DeviceCompositingWeights* weights);
void RenderWeightsCuda(const DeviceCompositingWeights& weights, const float* values, int channels, float* image);
void RenderWeightsBackwardCuda(const DeviceCompositingWeights& weights, const float* dimage, int channels,
                               float* dvalues);
size_t WeightsBytesCuda(const DeviceCompositingWeights& weights);
void WeightsToHostCuda(const DeviceCompositingWeights& weights, CompositingWeights* host);

}  // namespace carf::splat::cuda
