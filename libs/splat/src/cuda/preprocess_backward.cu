// Per-Gaussian backward of the projection on the device.
//
// Work mapping: one thread per Gaussian (blocks of 256). The compositing
// backward has already summed each Gaussian's record (RasterState::records,
// by Gaussian index); each thread chains its own record to its own gradient
// entries with the CPU backend's math (math/gaussian_preprocess.h).
#include "carf/splat/math/gaussian_preprocess.h"
#include "cuda/raster_state.h"

namespace carf::splat::cuda {
namespace {

__global__ void PreprocessBackwardKernel(size_t n, PinholeView<float> view, int C, const float* __restrict__ means,
                                         const float* __restrict__ log_scales, const float* __restrict__ rotations,
                                         const float* __restrict__ sh, int sh_degree,
                                         const float* __restrict__ conic_opacity,
                                         const uint8_t* __restrict__ rgb_clamped, const int* __restrict__ radii,
                                         const uint32_t* __restrict__ touched, const float* __restrict__ records,
                                         float* __restrict__ g_means, float* __restrict__ g_means2d,
                                         float* __restrict__ g_log_scales, float* __restrict__ g_rotations,
                                         float* __restrict__ g_logit_opacities, float* __restrict__ g_channels) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  const int per_gaussian = sh ? NumShCoeffs(sh_degree) * 3 : C;
  float* gc = g_channels + i * per_gaussian;
  if (radii[i] <= 0 || touched[i] == 0) {  // never composited: zero gradients
    for (int a = 0; a < 3; ++a) g_means[i * 3 + a] = g_log_scales[i * 3 + a] = 0.0f;
    for (int a = 0; a < 4; ++a) g_rotations[i * 4 + a] = 0.0f;
    g_means2d[i * 2] = g_means2d[i * 2 + 1] = 0.0f;
    g_logit_opacities[i] = 0.0f;
    for (int k = 0; k < per_gaussian; ++k) gc[k] = 0.0f;
    return;
  }
  const float* r = records + i * (kGColor + C);
  float dmean[3] = {0.0f, 0.0f, 0.0f};
  if (sh) {
    bool cl[3];
    for (int c = 0; c < 3; ++c) cl[c] = rgb_clamped[i * 3 + c] != 0;
    GaussianColorBackward(view, sh_degree, means + i * 3, sh + i * per_gaussian, cl, r + kGColor, gc, dmean);
  } else {
    for (int c = 0; c < C; ++c) gc[c] = r[kGColor + c];
  }
  const ProjectedGradient<float> pg = {{r[kGMeanX], r[kGMeanY]},
                                       {r[kGConicA], r[kGConicB], r[kGConicC]},
                                       r[kGOpacity],
                                       r[kGDepth]};
  g_means2d[i * 2] = pg.mean2d[0];
  g_means2d[i * 2 + 1] = pg.mean2d[1];
  ProjectGaussianBackward(view, means + i * 3, log_scales + i * 3, rotations + i * 4, conic_opacity[i * 4 + 3], pg,
                          dmean, g_log_scales + i * 3, g_rotations + i * 4, g_logit_opacities + i);
  for (int a = 0; a < 3; ++a) g_means[i * 3 + a] = dmean[a];
}

// Frozen geometry: the channel values' gradients alone (records N x C).
__global__ void ChannelsBackwardKernel(size_t n, PinholeView<float> view, int C, const float* __restrict__ means,
                                       const float* __restrict__ sh, int sh_degree,
                                       const uint8_t* __restrict__ rgb_clamped, const int* __restrict__ radii,
                                       const uint32_t* __restrict__ touched, const float* __restrict__ records,
                                       float* __restrict__ g_channels) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  const int per_gaussian = sh ? NumShCoeffs(sh_degree) * 3 : C;
  float* gc = g_channels + i * per_gaussian;
  if (radii[i] <= 0 || touched[i] == 0) {
    for (int k = 0; k < per_gaussian; ++k) gc[k] = 0.0f;
    return;
  }
  const float* r = records + i * C;
  if (sh) {
    bool cl[3];
    for (int c = 0; c < 3; ++c) cl[c] = rgb_clamped[i * 3 + c] != 0;
    float dmean[3] = {0.0f, 0.0f, 0.0f};  // the geometry is frozen: unused
    GaussianColorBackward(view, sh_degree, means + i * 3, sh + i * per_gaussian, cl, r, gc, dmean);
  } else {
    for (int c = 0; c < C; ++c) gc[c] = r[c];
  }
}

size_t ChannelValues(const RasterState& s) {
  return s.n * static_cast<size_t>(s.sh_mode ? NumShCoeffs(s.sh_degree) * 3 : s.channels);
}

}  // namespace

void PreprocessBackward(RasterState& s) {
  const size_t n = s.n;
  s.g_means.Reserve(n * 3);
  s.g_means2d.Reserve(n * 2);
  s.g_log_scales.Reserve(n * 3);
  s.g_rotations.Reserve(n * 4);
  s.g_logit_opacities.Reserve(n);
  s.g_channels.Reserve(ChannelValues(s));
  if (n == 0) return;
  CARF_LAUNCH(PreprocessBackwardKernel, BlocksFor(n), 256)(
      n, s.view, s.channels, s.in.means, s.in.log_scales, s.in.rotations, s.sh_mode ? s.in.channel_values : nullptr, s.sh_degree, s.conic_opacity.data(),
      s.sh_mode ? s.rgb_clamped.data() : nullptr, s.radii.data(), s.touched.data(), s.records.data(),
      s.g_means.data(), s.g_means2d.data(), s.g_log_scales.data(), s.g_rotations.data(), s.g_logit_opacities.data(),
      s.g_channels.data());
  CARF_CUDA_CHECK_LAUNCH("PreprocessBackwardKernel");
}

void PreprocessBackwardChannels(RasterState& s) {
  const size_t n = s.n;
  s.g_channels.Reserve(ChannelValues(s));
  if (n == 0) return;
  CARF_LAUNCH(ChannelsBackwardKernel, BlocksFor(n), 256)(n, s.view, s.channels, s.in.means,
                                                s.sh_mode ? s.in.channel_values : nullptr, s.sh_degree,
                                                s.sh_mode ? s.rgb_clamped.data() : nullptr, s.radii.data(),
                                                s.touched.data(), s.records.data(), s.g_channels.data());
  CARF_CUDA_CHECK_LAUNCH("ChannelsBackwardKernel");
}

}  // namespace carf::splat::cuda
