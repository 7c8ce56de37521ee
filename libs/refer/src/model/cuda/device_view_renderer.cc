#include "carf/refer/device_view_renderer.h"

#include "carf/core/cuda_memory.h"
#include "carf/core/error.h"
#include "carf/splat/device_raster.h"

namespace carf::refer {

using carf::cuda::DeviceBuffer;

struct DeviceViewRenderer::Device {
  DeviceBuffer<float> means, log_scales, rotations, logit_opacities, zeros, image, dlogits;
  splat::RasterInputs<float> Inputs(size_t n, const float* features) const {
    splat::RasterInputs<float> in;
    in.num_gaussians = n;
    in.means = means.data();
    in.log_scales = log_scales.data();
    in.rotations = rotations.data();
    in.logit_opacities = logit_opacities.data();
    in.features = features;
    in.num_features = 1;
    return in;
  }
};

DeviceViewRenderer::DeviceViewRenderer(const splat::GaussianSet& gaussians, std::vector<splat::RasterCamera> cameras)
    : num_gaussians_(gaussians.size()), cameras_(std::move(cameras)) {
  if (!splat::DeviceRasterAvailable())
    ThrowInput("renders on the GPU: no usable CUDA device on this machine; use --device cpu");
  dev_ = std::make_unique<Device>();
  dev_->means.Upload(gaussians.means.data(), gaussians.means.size());
  dev_->log_scales.Upload(gaussians.log_scales.data(), gaussians.log_scales.size());
  dev_->rotations.Upload(gaussians.rotations.data(), gaussians.rotations.size());
  dev_->logit_opacities.Upload(gaussians.logit_opacities.data(), gaussians.logit_opacities.size());
  dev_->zeros.Zero(num_gaussians_);
  options_.device = splat::RasterDevice::kCuda;
  options_.render_depth = false;
  options_.channel_grads_only = true;
  weights_.resize(cameras_.size());
}

DeviceViewRenderer::~DeviceViewRenderer() = default;

size_t DeviceViewRenderer::DefaultBudgetBytes() {
  size_t free = 0, total = 0;
  CARF_CUDA_CHECK(cudaMemGetInfo(&free, &total));
  return free / 10 * 4;
}

size_t DeviceViewRenderer::CaptureWeights(const std::vector<int>& views, size_t budget_bytes) {
  size_t added = 0;
  for (int v : views) {
    if (weights_[static_cast<size_t>(v)]) continue;
    splat::RasterContext<float> context;
    splat::DeviceRasterOutput output;
    splat::RasterizeForwardOnDevice(dev_->Inputs(num_gaussians_, dev_->zeros.data()), cameras_[static_cast<size_t>(v)],
                                    options_, &context, &output);
    auto w = std::make_unique<splat::DeviceCompositingWeights>();
    splat::CaptureCompositingWeightsOnDevice(context, w.get());
    if (cache_bytes_ + w->bytes() > budget_bytes) break;
    cache_bytes_ += w->bytes();
    weights_[static_cast<size_t>(v)] = std::move(w);
    ++added;
  }
  return added;
}

size_t DeviceViewRenderer::num_cached() const {
  size_t n = 0;
  for (const auto& w : weights_) n += w != nullptr;
  return n;
}

size_t DeviceViewRenderer::Pixels(int view) const {
  const splat::RasterCamera& c = cameras_[static_cast<size_t>(view)];
  return static_cast<size_t>(c.width) * static_cast<size_t>(c.height);
}

const float* DeviceViewRenderer::Render(int view, const float* logits) {
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    float* image = dev_->image.Reserve(Pixels(view));
    splat::RenderWithWeightsOnDevice(*w, logits, 1, image);
    return image;
  }
  splat::DeviceRasterOutput output;
  splat::RasterizeForwardOnDevice(dev_->Inputs(num_gaussians_, logits), cameras_[static_cast<size_t>(view)], options_,
                                  &context_, &output);
  logits_ = logits;
  context_view_ = view;
  return output.image;
}

const float* DeviceViewRenderer::Backward(int view, const float* dimage) {
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    float* dlogits = dev_->dlogits.Reserve(num_gaussians_);
    splat::RenderWithWeightsBackwardOnDevice(*w, dimage, 1, dlogits);
    return dlogits;
  }
  CARF_ASSERT(context_view_ == view);  // Backward follows the Render of the same view
  splat::RasterOutputGrads<float> og;
  og.image = dimage;
  splat::DeviceRasterGradients grads;
  splat::RasterizeBackwardOnDevice(dev_->Inputs(num_gaussians_, logits_), cameras_[static_cast<size_t>(view)],
                                   options_, og, &context_, &grads);
  return grads.channels;
}

}  // namespace carf::refer
