// Photometric losses and metrics on planar images (C x H x W, values in [0, 1]).
//
// SSIM is the Inria reference's: an 11x11 Gaussian window (sigma 1.5) applied
// per channel as a zero-padded "same" convolution, C1 = 0.01^2, C2 = 0.03^2,
// averaged over every pixel and channel (so border pixels see a shrunk,
// zero-padded window exactly like torch's conv2d with padding 5).
// The training loss is (1 - lambda) L1 + lambda (1 - SSIM).
#pragma once

#include <cstddef>
#include <vector>

namespace carf::gs_train {

struct PlanarImageShape {
  int channels = 0, height = 0, width = 0;
  size_t size() const { return static_cast<size_t>(channels) * height * width; }
};

// Mean SSIM of `a` against `b`. When grad_a is given it receives dSSIM/da
// (same shape).
template <typename T>
T Ssim(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a = nullptr);

// Mean absolute difference; grad_a (optional) gets d/da = sign(a - b) / size.
template <typename T>
T L1(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a = nullptr);

struct PhotometricLoss {
  double loss = 0.0, l1 = 0.0, ssim = 0.0;
  double psnr = 0.0;  // of `rendered` against `target`, as Psnr()
};

// (1 - lambda) L1 + lambda (1 - SSIM) of `rendered` against `target`, and its
// gradient with respect to `rendered` in *grad (resized). The L1 term, the
// gradient and the PSNR come from one pass over the pixels on the thread
// pool (sums in double over fixed bands: independent of scheduling).
PhotometricLoss PhotometricLossAndGradient(const PlanarImageShape& shape, const float* rendered,
                                           const float* target, double ssim_lambda, std::vector<float>* grad);

// PSNR in dB for [0, 1] images, from the mean squared error over all values
// (inf for identical images).
double Psnr(const PlanarImageShape& shape, const float* a, const float* b);

}  // namespace carf::gs_train
