#include "carf/refer/view_renderer.h"

#include "carf/core/error.h"

namespace carf::refer {

ViewRenderer::ViewRenderer(const splat::GaussianSet& gaussians, std::vector<splat::RasterCamera> cameras,
                           splat::RasterDevice device)
    : gaussians_(&gaussians), cameras_(std::move(cameras)) {
  options_.device = device;
  options_.render_depth = false;
  options_.channel_grads_only = true;
  weights_.resize(cameras_.size());
}

size_t ViewRenderer::CaptureWeights(const std::vector<int>& views, size_t budget_bytes) {
  std::vector<float> zeros(gaussians_->size(), 0.0f);
  size_t added = 0;
  for (int v : views) {
    if (weights_[static_cast<size_t>(v)]) continue;
    splat::RasterContext<float> context;
    splat::RasterOutput<float> output;
    splat::RasterizeForward(splat::FeatureInputs(*gaussians_, zeros.data(), 1), cameras_[static_cast<size_t>(v)],
                            options_, &context, &output);
    auto w = std::make_unique<splat::CompositingWeights>();
    splat::CaptureCompositingWeights(context, w.get());
    if (cache_bytes_ + w->bytes() > budget_bytes) break;
    cache_bytes_ += w->bytes();
    weights_[static_cast<size_t>(v)] = std::move(w);
    ++added;
  }
  return added;
}

size_t ViewRenderer::num_cached() const {
  size_t n = 0;
  for (const auto& w : weights_) n += w != nullptr;
  return n;
}

size_t ViewRenderer::Pixels(int view) const {
  const splat::RasterCamera& c = cameras_[static_cast<size_t>(view)];
  return static_cast<size_t>(c.width) * static_cast<size_t>(c.height);
}

void ViewRenderer::Render(int view, const float* logits, std::vector<float>* image) {
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    splat::RenderWithWeights(*w, logits, 1, image);
    return;
  }
  logits_.assign(logits, logits + gaussians_->size());
  splat::RasterizeForward(splat::FeatureInputs(*gaussians_, logits_.data(), 1), cameras_[static_cast<size_t>(view)],
                          options_, &context_, &output_);
  context_view_ = view;
  image->swap(output_.image);
}

void ViewRenderer::Backward(int view, const float* dimage, std::vector<float>* dlogits) {
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    splat::RenderWithWeightsBackward(*w, dimage, 1, dlogits, &scratch_);
    return;
  }
  CARF_ASSERT(context_view_ == view);  // Backward follows the Render of the same view
  splat::RasterOutputGrads<float> og;
  og.image = dimage;
  splat::RasterizeBackward(splat::FeatureInputs(*gaussians_, logits_.data(), 1), cameras_[static_cast<size_t>(view)],
                           options_, og, &context_, &grads_);
  dlogits->swap(grads_.features);
}

void ViewRenderer::Backproject(int view, const float* images, int channels, std::vector<float>* out) {
  CARF_ASSERT(channels >= 1 && channels <= 32);
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    splat::RenderWithWeightsBackward(*w, images, channels, out, &scratch_);
    return;
  }
  // The rasterizer's channel gradient of sum_p images(p) . render(p) is exactly the back-projection.
  const std::vector<float> zeros(gaussians_->size() * static_cast<size_t>(channels), 0.0f);
  const splat::RasterInputs<float> inputs = splat::FeatureInputs(*gaussians_, zeros.data(), channels);
  const splat::RasterCamera& camera = cameras_[static_cast<size_t>(view)];
  splat::RasterContext<float> context;
  splat::RasterOutput<float> output;
  splat::RasterGradients<float> grads;
  splat::RasterizeForward(inputs, camera, options_, &context, &output);
  splat::RasterOutputGrads<float> og;
  og.image = images;
  splat::RasterizeBackward(inputs, camera, options_, og, &context, &grads);
  out->swap(grads.features);
}

void ViewRenderer::RenderChannels(int view, const float* values, int channels, std::vector<float>* image) {
  CARF_ASSERT(channels >= 1 && channels <= 32);
  if (const auto& w = weights_[static_cast<size_t>(view)]) {
    splat::RenderWithWeights(*w, values, channels, image);
    return;
  }
  const splat::RasterInputs<float> inputs = splat::FeatureInputs(*gaussians_, values, channels);
  splat::RasterContext<float> context;
  splat::RasterOutput<float> output;
  splat::RasterizeForward(inputs, cameras_[static_cast<size_t>(view)], options_, &context, &output);
  image->swap(output.image);
}

}  // namespace carf::refer
