// Renders of per-Gaussian logits over frozen geometry, per training view, by
// one of two exact paths (design notes §5, docs/refer.md):
//   cached   the view's compositing weights, captured once: a sparse product
//            and its transpose (splat/weight_cache.h);
//   raster   the rasterizer with one feature channel and channel_grads_only.
// CaptureWeights caches views in the order given until a memory budget is
// used; the rest are re-rasterised. Both paths give the same values up to
// float rounding.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "carf/refer/objective.h"
#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"

namespace carf::refer {

class ViewRenderer : public LogitRenderer<float> {
 public:
  // `gaussians` must outlive the renderer.
  ViewRenderer(const splat::GaussianSet& gaussians, std::vector<splat::RasterCamera> cameras,
               splat::RasterDevice device = splat::RasterDevice::kCpu);

  // Captures the weights of `views` in order while the total stays within
  // budget_bytes; returns the number cached.
  size_t CaptureWeights(const std::vector<int>& views, size_t budget_bytes);
  bool cached(int view) const { return weights_[static_cast<size_t>(view)] != nullptr; }
  const splat::CompositingWeights* weights(int view) const { return weights_[static_cast<size_t>(view)].get(); }
  size_t num_cached() const;
  size_t cache_bytes() const { return cache_bytes_; }

  size_t Pixels(int view) const override;
  void Render(int view, const float* logits, std::vector<float>* image) override;
  void Backward(int view, const float* dimage, std::vector<float>* dlogits) override;

  // out (N x C, resized) = sum over pixels of w_i(p) images[c][p] for C
  // images of the view (C x pixels, 1 <= C <= 32): the transpose of a render,
  // for several images at once (the lift's votes, lift.h). Independent of
  // Render/Backward's state.
  void Backproject(int view, const float* images, int channels, std::vector<float>* out);
  // image (C x pixels, resized) = the render of `values` (N x C, 1 <= C <= 32):
  // several channels of one view at once. Independent of Render/Backward's state.
  void RenderChannels(int view, const float* values, int channels, std::vector<float>* image);

 private:
  const splat::GaussianSet* gaussians_;
  std::vector<splat::RasterCamera> cameras_;
  splat::RasterOptions options_;
  std::vector<std::unique_ptr<splat::CompositingWeights>> weights_;
  size_t cache_bytes_ = 0;
  splat::WeightsBackwardScratch scratch_;
  // Re-rasterising: the context of the last forward and the logits it used.
  splat::RasterContext<float> context_;
  splat::RasterOutput<float> output_;
  splat::RasterGradients<float> grads_;
  std::vector<float> logits_;
  int context_view_ = -1;
};

}  // namespace carf::refer
