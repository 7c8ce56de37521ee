// ViewRenderer (view_renderer.h) on a CUDA device: renders of per-Gaussian
// logits over frozen geometry with captured compositing weights in device
// memory (splat/device_weights.h) for as many views as a budget holds, and
// the CUDA rasterizer (one channel, channel-only backward) on Gaussians kept
// on the device for the rest. Both paths give the CPU renderer's values up
// to float rounding. CUDA builds only.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "carf/refer/device_objective.h"
#include "carf/splat/device_weights.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

class DeviceViewRenderer : public DeviceLogitRenderer {
 public:
  // InputError without a usable device.
  DeviceViewRenderer(const splat::GaussianSet& gaussians, std::vector<splat::RasterCamera> cameras);
  ~DeviceViewRenderer() override;

  // The default budget of the captured weights (--cache-mb unset): 40 % of
  // the device memory free now, leaving the rest to the step's buffers
  // (by their sizes about 1,400 floats per Gaussian, ~6 GB at 1M, with the
  // paper's model) and the rasterizer.
  static size_t DefaultBudgetBytes();

  // Captures the weights of `views` in order while the device bytes stay
  // within budget_bytes; returns the number cached.
  size_t CaptureWeights(const std::vector<int>& views, size_t budget_bytes);
  bool cached(int view) const { return weights_[static_cast<size_t>(view)] != nullptr; }
  size_t num_cached() const;
  size_t cache_bytes() const { return cache_bytes_; }

  size_t Pixels(int view) const override;
  const float* Render(int view, const float* logits) override;
  const float* Backward(int view, const float* dimage) override;

 private:
  struct Device;  // the Gaussians' device copies and the output buffers
  std::unique_ptr<Device> dev_;
  size_t num_gaussians_ = 0;
  std::vector<splat::RasterCamera> cameras_;
  splat::RasterOptions options_;
  std::vector<std::unique_ptr<splat::DeviceCompositingWeights>> weights_;
  size_t cache_bytes_ = 0;
  splat::RasterContext<float> context_;
  const float* logits_ = nullptr;  // the last re-rasterised render's input
  int context_view_ = -1;
};

}  // namespace carf::refer
