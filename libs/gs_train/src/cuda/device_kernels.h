// Launchers of the pretraining's device kernels (internal; CUDA builds).
// Host-visible: raw device pointers, no CUDA types. Each launches on the
// default stream; the ones that return values synchronise.
#pragma once

#include <cstddef>
#include <cstdint>

namespace carf::gs_train::cuda {

// Scratch of DevicePhotometricLoss: planes of the blurred moments and
// adjoints, and the sums (owned by the caller, grown as needed).
struct LossScratch;
LossScratch* NewLossScratch();
void DeleteLossScratch(LossScratch* scratch);

struct DeviceLossSums {
  double ssim = 0, abs_sum = 0, sq_sum = 0;
};

// The photometric loss of image_loss.h on the device: grad (C x H x W) =
// d/drendered of (1 - lambda) L1 + lambda (1 - SSIM); returns the SSIM mean
// and the sums of |d| and d^2 (d = rendered - target), in double.
DeviceLossSums DevicePhotometricLoss(int channels, int height, int width, const float* rendered,
                                     const float* target, double ssim_lambda, float* grad, LossScratch* scratch);

// DensifyStats::Accumulate on the device.
void DeviceAccumulateStats(size_t n, const float* grad_means2d, const int* radii, int width, int height,
                           float* grad_accum, int32_t* denom, float* max_radii);

// Whether every value of every (array, count) is finite: one kernel per
// array into one flag, one synchronising read.
struct DeviceSpan {
  const float* values;
  size_t count;
};
bool DeviceAllFinite(const DeviceSpan* spans, size_t num_spans);

}  // namespace carf::gs_train::cuda
