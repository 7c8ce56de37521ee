// Validation and dispatch of the rasterizer; the stages live in cpu/ and,
// in builds with CUDA, cuda/.
#include "carf/splat/rasterizer.h"

#include <type_traits>

#include "carf/core/device.h"
#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/splat/device_raster.h"
#include "carf/splat/math/compositing.h"
#include "carf/splat/math/sh.h"
#include "cpu/cpu_rasterizer.h"
#if defined(CARF_WITH_CUDA)
#include "cuda/cuda_rasterizer.h"
#endif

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

// Whether this call runs on the CUDA backend: InputError when it was asked
// for and cannot (no backend in this build, no device, or double precision).
template <typename T>
bool UseCuda(const RasterOptions& options) {
  if (options.device != RasterDevice::kCuda) return false;
#if defined(CARF_WITH_CUDA)
  if (!std::is_same_v<T, float>) ThrowInput("rasterizer: the CUDA backend renders in float only; use --device cpu");
  if (!cuda::DeviceUsable()) ThrowInput("rasterizer: no usable CUDA device on this machine; use --device cpu");
  return true;
#else
  ThrowInput("rasterizer: the CUDA backend is not available in this build; use --device cpu");
#endif
}

// Validation and the context's shape fields, shared by both backends and
// the device-resident API; returns the background (C values).
template <typename T>
std::vector<T> BeginForward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                            RasterContext<T>* ctx) {
  inputs.Check();
  camera.Check();
  const int C = inputs.channels();
  std::vector<T> bg = Background<T>(options, C);
  ctx->width = camera.width;
  ctx->height = camera.height;
  ctx->tiles_x = (camera.width + kTileSize - 1) / kTileSize;
  ctx->tiles_y = (camera.height + kTileSize - 1) / kTileSize;
  ctx->channels = C;
  ctx->num_gaussians = inputs.num_gaussians;
  ctx->view = cpu::MakeView<T>(camera);
  ctx->render_depth = options.render_depth;
  ctx->forward_device = options.device;
  return bg;
}

template <typename T>
void BeginBackward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                   const RasterOutputGrads<T>& output_grads, const RasterContext<T>& ctx) {
  inputs.Check();
  if (ctx.forward_device != options.device)
    throw InternalError("rasterizer: backward on another device than its forward pass");
  if (ctx.num_gaussians != inputs.num_gaussians || ctx.width != camera.width || ctx.height != camera.height ||
      ctx.channels != inputs.channels())
    throw InternalError("rasterizer: backward called with inputs that do not match the forward pass");
  if (!output_grads.image) ThrowInput("rasterizer: backward needs the image gradient");
}

}  // namespace

template <typename T>
void RasterizeForward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                      RasterContext<T>* ctx, RasterOutput<T>* out) {
  CARF_ASSERT(ctx != nullptr && out != nullptr);
  const bool cuda = UseCuda<T>(options);
  const std::vector<T> bg = BeginForward(inputs, camera, options, ctx);
#if defined(CARF_WITH_CUDA)
  if constexpr (std::is_same_v<T, float>) {
    if (cuda) {
      DeviceRasterOutput device;
      cuda::ForwardCuda(inputs, false, options, bg.data(), ctx, &device);
      cuda::DownloadOutput(device, inputs.num_gaussians, out);
      return;
    }
  }
#endif
  (void)cuda;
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
  const bool cuda = UseCuda<T>(options);
  BeginBackward(inputs, camera, options, output_grads, *ctx);
#if defined(CARF_WITH_CUDA)
  if constexpr (std::is_same_v<T, float>) {
    if (cuda) {
      DeviceRasterGradients device;
      cuda::BackwardCuda(inputs, false, options, output_grads, ctx, &device);
      cuda::DownloadGradients(device, inputs, grads);
      return;
    }
  }
#endif
  (void)cuda;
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

bool DeviceRasterAvailable() {
#if defined(CARF_WITH_CUDA)
  return cuda::DeviceUsable();
#else
  return false;
#endif
}

RasterDevice ResolveRasterDevice(const std::string& flag) {
  const Device device = ResolveDevice(flag);  // InputError: a bad flag, or cuda where there is none
  if (device == Device::kCuda && DeviceRasterAvailable()) return RasterDevice::kCuda;
  if (device == Device::kCuda) {
    if (flag == "cuda") ThrowInput("--device cuda: the rasterizer cannot use this machine's CUDA device");
    log::Info("--device auto: the rasterizer cannot use the CUDA device; using the CPU");
  } else if (flag == "auto" && CudaCompiled()) {
    // The usual laptop case: said under -v only, so a run's stderr stays its own (one line per error).
    log::Debug("--device auto: no usable CUDA device; using the CPU");
  }
  return RasterDevice::kCpu;
}

void RasterizeForwardOnDevice(const RasterInputs<float>& inputs, const RasterCamera& camera,
                              const RasterOptions& options, RasterContext<float>* ctx, DeviceRasterOutput* out) {
  CARF_ASSERT(ctx != nullptr && out != nullptr);
  RasterOptions o = options;
  o.device = RasterDevice::kCuda;
  UseCuda<float>(o);
  const std::vector<float> bg = BeginForward(inputs, camera, o, ctx);
#if defined(CARF_WITH_CUDA)
  cuda::ForwardCuda(inputs, true, o, bg.data(), ctx, out);
#endif
}

void RasterizeBackwardOnDevice(const RasterInputs<float>& inputs, const RasterCamera& camera,
                               const RasterOptions& options, const RasterOutputGrads<float>& output_grads,
                               RasterContext<float>* ctx, DeviceRasterGradients* grads) {
  CARF_ASSERT(ctx != nullptr && grads != nullptr);
  RasterOptions o = options;
  o.device = RasterDevice::kCuda;
  UseCuda<float>(o);
  BeginBackward(inputs, camera, o, output_grads, *ctx);
#if defined(CARF_WITH_CUDA)
  cuda::BackwardCuda(inputs, true, o, output_grads, ctx, grads);
#endif
}

size_t DeviceRasterBytes(const RasterContext<float>& ctx) {
#if defined(CARF_WITH_CUDA)
  return cuda::StateBytes(ctx);
#else
  (void)ctx;
  return 0;
#endif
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
