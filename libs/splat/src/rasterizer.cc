// Validation and dispatch of the rasterizer; the stages live in cpu/.
#include "carf/splat/rasterizer.h"

#include "carf/core/error.h"
#include "carf/splat/math/compositing.h"
#include "carf/splat/math/sh.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat {

template <typename T>
void RasterInputs<T>::Check() const {
  if (num_gaussians > 0 && (!means || !log_scales || !rotations || !logit_opacities))
    ThrowInput("rasterizer: Gaussian parameter arrays are missing");
  if ((sh != nullptr) == (features != nullptr))
    ThrowInput("rasterizer: give exactly one channel source (SH or per-Gaussian features)");
  if (sh && (sh_degree < 0 || sh_degree > kMaxShDegree)) ThrowInput("rasterizer: SH degree {} is not in 0..3", sh_degree);
  if (features && (num_features < 1 || num_features > kMaxChannels))
    ThrowInput("rasterizer: {} channels; 1..{} are supported", num_features, kMaxChannels);
  if (num_gaussians >= (size_t(1) << 32)) ThrowInput("rasterizer: too many Gaussians ({})", num_gaussians);
}

RasterInputs<float> ShInputs(const GaussianSet& g) {
  g.Check();
  RasterInputs<float> in;
  in.num_gaussians = g.size();
  in.means = g.means.data();
  in.log_scales = g.log_scales.data();
  in.rotations = g.rotations.data();
  in.logit_opacities = g.logit_opacities.data();
  in.sh = g.sh.data();
  in.sh_degree = g.sh_degree;
  static const float kDummy = 0.0f;  // non-null for an empty set
  if (!in.sh) in.sh = &kDummy;
  return in;
}

RasterInputs<float> FeatureInputs(const GaussianSet& g, const float* features, int num_channels) {
  RasterInputs<float> in = ShInputs(g);
  in.sh = nullptr;
  in.sh_degree = 0;
  in.features = features;
  in.num_features = num_channels;
  static const float kDummy = 0.0f;
  if (!in.features && g.size() == 0) in.features = &kDummy;
  return in;
}

RasterInputs<float> ExtraInputs(const GaussianSet& g) {
  if (g.num_extra < 1) ThrowInput("rasterizer: the Gaussian set has no extra channels");
  return FeatureInputs(g, g.extra.data(), g.num_extra);
}

namespace {

template <typename T>
std::vector<T> Background(const RasterOptions& options, int channels) {
  if (!options.background.empty() && static_cast<int>(options.background.size()) != channels)
    ThrowInput("rasterizer: background has {} values for {} channels", options.background.size(), channels);
  std::vector<T> bg(channels, T(0));
  for (size_t c = 0; c < options.background.size(); ++c) bg[c] = T(options.background[c]);
  return bg;
}

void CheckDevice(const RasterOptions& options) {
  if (options.device == RasterDevice::kCuda)
    throw InputError("rasterizer: the CUDA backend is not available in this build; use --device cpu");
}

}  // namespace

template <typename T>
void RasterizeForward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                      RasterContext<T>* ctx, RasterOutput<T>* out) {
  CARF_ASSERT(ctx != nullptr && out != nullptr);
  inputs.Check();
  camera.Check();
  CheckDevice(options);
  const int C = inputs.channels();
  const std::vector<T> bg = Background<T>(options, C);
  ctx->width = camera.width;
  ctx->height = camera.height;
  ctx->tiles_x = (camera.width + kTileSize - 1) / kTileSize;
  ctx->tiles_y = (camera.height + kTileSize - 1) / kTileSize;
  ctx->channels = C;
  ctx->num_gaussians = inputs.num_gaussians;
  ctx->view = cpu::MakeView<T>(camera);
  ctx->render_depth = options.render_depth;
  cpu::PreprocessCpu(inputs, ctx);
  cpu::BinGaussiansCpu(ctx);
  const T* colors = inputs.sh ? ctx->colors.data() : inputs.features;
  cpu::RenderTilesCpu(colors, bg.data(), ctx, out);
  out->radii = ctx->radii;
}

template <typename T>
void RasterizeBackward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                       const RasterOutputGrads<T>& output_grads, RasterContext<T>* ctx, RasterGradients<T>* grads) {
  CARF_ASSERT(ctx != nullptr && grads != nullptr);
  inputs.Check();
  CheckDevice(options);
  if (ctx->num_gaussians != inputs.num_gaussians || ctx->width != camera.width || ctx->height != camera.height ||
      ctx->channels != inputs.channels())
    throw InternalError("rasterizer: backward called with inputs that do not match the forward pass");
  if (!output_grads.image) ThrowInput("rasterizer: backward needs the image gradient");
  const std::vector<T> bg = Background<T>(options, ctx->channels);
  const T* colors = inputs.sh ? ctx->colors.data() : inputs.features;
  if (options.channel_grads_only) {
    cpu::RenderTilesBackwardChannelsCpu(output_grads, ctx);
    cpu::PreprocessBackwardChannelsCpu(inputs, ctx, grads);
    return;
  }
  cpu::RenderTilesBackwardCpu(colors, bg.data(), output_grads, ctx);
  cpu::PreprocessBackwardCpu(inputs, ctx, grads);
}

template struct RasterInputs<float>;
template struct RasterInputs<double>;
template void RasterizeForward<float>(const RasterInputs<float>&, const RasterCamera&, const RasterOptions&,
                                      RasterContext<float>*, RasterOutput<float>*);
template void RasterizeForward<double>(const RasterInputs<double>&, const RasterCamera&, const RasterOptions&,
                                       RasterContext<double>*, RasterOutput<double>*);
template void RasterizeBackward<float>(const RasterInputs<float>&, const RasterCamera&, const RasterOptions&,
                                       const RasterOutputGrads<float>&, RasterContext<float>*,
                                       RasterGradients<float>*);
template void RasterizeBackward<double>(const RasterInputs<double>&, const RasterCamera&, const RasterOptions&,
                                        const RasterOutputGrads<double>&, RasterContext<double>*,
                                        RasterGradients<double>*);

}  // namespace carf::splat
