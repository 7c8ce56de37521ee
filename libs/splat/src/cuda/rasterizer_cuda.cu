// The CUDA backend's entry points (cuda_rasterizer.h): inputs onto the
// device (or in place), the device stages in order, results back on request.
// Shapes and validation are rasterizer.cc's.
#include <memory>
#include <vector>

#include "carf/core/device.h"
#include "carf/splat/math/sh.h"
#include "cuda/cuda_rasterizer.h"
#include "cuda/raster_state.h"

namespace carf::splat::cuda {
namespace {

// The context's device state, created on first use.
RasterState& StateOf(RasterContext<float>* ctx) {
  if (!ctx->device_state) ctx->device_state = std::make_shared<RasterState>();
  return *ctx->device_state;
}

size_t ChannelValueCount(const RasterInputs<float>& in) {
  return in.num_gaussians * static_cast<size_t>(in.sh ? NumShCoeffs(in.sh_degree) * 3 : in.num_features);
}

void SetInputs(const RasterInputs<float>& in, bool on_device, RasterState& s) {
  const size_t n = in.num_gaussians;
  const float* channels = in.sh ? in.sh : in.features;
  if (on_device) {
    s.in = {in.means, in.log_scales, in.rotations, in.logit_opacities, channels};
    return;
  }
  s.up_means.Upload(in.means, n * 3);
  s.up_log_scales.Upload(in.log_scales, n * 3);
  s.up_rotations.Upload(in.rotations, n * 4);
  s.up_logit_opacities.Upload(in.logit_opacities, n);
  s.up_channel_values.Upload(channels, ChannelValueCount(in));
  s.in = {s.up_means.data(), s.up_log_scales.data(), s.up_rotations.data(), s.up_logit_opacities.data(),
          s.up_channel_values.data()};
}

template <typename T>
void DownloadInto(const T* device, size_t n, std::vector<T>* out) {
  out->resize(n);
  if (n) CARF_CUDA_CHECK(cudaMemcpy(out->data(), device, n * sizeof(T), cudaMemcpyDeviceToHost));
}

}  // namespace

bool DeviceUsable() { return CudaDeviceCount() > 0; }

void ForwardCuda(const RasterInputs<float>& in, bool on_device, const RasterOptions& options, const float* background,
                 RasterContext<float>* ctx, DeviceRasterOutput* out) {
  RasterState& s = StateOf(ctx);
  s.width = ctx->width;
  s.height = ctx->height;
  s.tiles_x = ctx->tiles_x;
  s.tiles_y = ctx->tiles_y;
  s.channels = ctx->channels;
  s.n = in.num_gaussians;
  s.sh_mode = in.sh != nullptr;
  s.sh_degree = in.sh ? in.sh_degree : 0;
  s.render_depth = options.render_depth;
  s.view = ctx->view;
  SetInputs(in, on_device, s);
  s.background.Upload(background, static_cast<size_t>(s.channels));
  Preprocess(s);
  BinGaussians(s);
  RenderForward(s);
  out->width = s.width;
  out->height = s.height;
  out->channels = s.channels;
  out->image = s.image.data();
  out->depth = s.render_depth ? s.depth.data() : nullptr;
  out->alpha = s.alpha.data();
  out->radii = s.radii.data();
}

void BackwardCuda(const RasterInputs<float>& in, bool on_device, const RasterOptions& options,
                  const RasterOutputGrads<float>& og, RasterContext<float>* ctx, DeviceRasterGradients* g) {
  RasterState& s = StateOf(ctx);
  const size_t plane = s.pixels();
  if (on_device) {
    SetInputs(in, true, s);  // the caller's arrays (the forward's, by the API's contract)
    s.dimage = og.image;
    s.ddepth = og.depth;
    s.dalpha = og.alpha;
  } else {
    s.up_dimage.Upload(og.image, plane * s.channels);
    s.dimage = s.up_dimage.data();
    s.ddepth = s.dalpha = nullptr;
    if (og.depth && !options.channel_grads_only) {
      s.up_ddepth.Upload(og.depth, plane);
      s.ddepth = s.up_ddepth.data();
    }
    if (og.alpha && !options.channel_grads_only) {
      s.up_dalpha.Upload(og.alpha, plane);
      s.dalpha = s.up_dalpha.data();
    }
  }
  *g = DeviceRasterGradients{};
  if (options.channel_grads_only) {
    RenderBackwardChannels(s);
    PreprocessBackwardChannels(s);
    g->channels = s.g_channels.data();
    return;
  }
  RenderBackward(s);
  PreprocessBackward(s);
  g->means = s.g_means.data();
  g->means2d = s.g_means2d.data();
  g->log_scales = s.g_log_scales.data();
  g->rotations = s.g_rotations.data();
  g->logit_opacities = s.g_logit_opacities.data();
  g->channels = s.g_channels.data();
}

void DownloadOutput(const DeviceRasterOutput& d, size_t n, RasterOutput<float>* out) {
  const size_t plane = static_cast<size_t>(d.width) * d.height;
  out->width = d.width;
  out->height = d.height;
  out->channels = d.channels;
  DownloadInto(d.image, plane * d.channels, &out->image);
  if (d.depth) {
    DownloadInto(d.depth, plane, &out->depth);
  } else {
    out->depth.clear();
  }
  DownloadInto(d.alpha, plane, &out->alpha);
  DownloadInto(d.radii, n, &out->radii);
}

void DownloadGradients(const DeviceRasterGradients& d, const RasterInputs<float>& in, RasterGradients<float>* g) {
  const size_t n = in.num_gaussians;
  std::vector<float>& channel_grads = in.sh ? g->sh : g->features;
  (in.sh ? g->features : g->sh).clear();
  DownloadInto(d.channels, ChannelValueCount(in), &channel_grads);
  if (!d.means) {  // channel-only
    g->means.clear();
    g->means2d.clear();
    g->log_scales.clear();
    g->rotations.clear();
    g->logit_opacities.clear();
    return;
  }
  DownloadInto(d.means, n * 3, &g->means);
  DownloadInto(d.means2d, n * 2, &g->means2d);
  DownloadInto(d.log_scales, n * 3, &g->log_scales);
  DownloadInto(d.rotations, n * 4, &g->rotations);
  DownloadInto(d.logit_opacities, n, &g->logit_opacities);
}

size_t StateBytes(const RasterContext<float>& ctx) {
  if (!ctx.device_state) return 0;
  return ctx.device_state->Bytes();
}

}  // namespace carf::splat::cuda
