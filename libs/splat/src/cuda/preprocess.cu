// Per-Gaussian projection on the device.
//
// Work mapping: one thread per Gaussian (blocks of 256); the math is the CPU
// backend's (math/gaussian_preprocess.h), each thread writes only its own
// Gaussian's entries.
#include "carf/splat/math/gaussian_preprocess.h"
#include "cuda/raster_state.h"

namespace carf::splat::cuda {
namespace {

__global__ void PreprocessKernel(size_t n, PinholeView<float> view, int width, int height, int tiles_x, int tiles_y,
                                 const float* __restrict__ means, const float* __restrict__ log_scales,
                                 const float* __restrict__ rotations, const float* __restrict__ logit_opacities,
                                 const float* __restrict__ sh, int sh_degree, float* __restrict__ mean2d,
                                 float* __restrict__ conic_opacity, float* __restrict__ depths,
                                 float* __restrict__ colors, uint8_t* __restrict__ rgb_clamped,
                                 int* __restrict__ radii, int* __restrict__ bins, uint32_t* __restrict__ touched) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  radii[i] = 0;
  touched[i] = 0;
  int* b = bins + i * 4;
  b[0] = b[1] = b[2] = b[3] = 0;
  ProjectedGaussian<float> pg;
  if (!ProjectGaussian(view, width, height, tiles_x, tiles_y, means + i * 3, log_scales + i * 3, rotations + i * 4,
                       logit_opacities[i], &pg))
    return;
  if (sh) {
    bool cl[3];
    const int K = NumShCoeffs(sh_degree);
    GaussianColor(view, sh_degree, means + i * 3, sh + i * K * 3, colors + i * 3, cl);
    for (int c = 0; c < 3; ++c) rgb_clamped[i * 3 + c] = cl[c] ? 1 : 0;
  }
  mean2d[i * 2] = pg.mean2d[0];
  mean2d[i * 2 + 1] = pg.mean2d[1];
  float* co = conic_opacity + i * 4;
  co[0] = pg.conic[0];
  co[1] = pg.conic[1];
  co[2] = pg.conic[2];
  co[3] = pg.opacity;
  depths[i] = pg.depth;
  radii[i] = pg.radius;
  if (BinRect(pg.rect, pg.footprint, b)) touched[i] = static_cast<uint32_t>((b[2] - b[0]) * (b[3] - b[1]));
}

}  // namespace

void Preprocess(RasterState& s) {
  const size_t n = s.n;
  s.mean2d.Reserve(n * 2);
  s.conic_opacity.Reserve(n * 4);
  s.depths.Reserve(n);
  s.radii.Reserve(n);
  s.bins.Reserve(n * 4);
  s.touched.Reserve(n);
  if (s.sh_mode) {
    s.colors.Reserve(n * 3);
    s.rgb_clamped.Reserve(n * 3);
  }
  if (n == 0) return;
  CARF_LAUNCH(PreprocessKernel, BlocksFor(n), 256)(
      n, s.view, s.width, s.height, s.tiles_x, s.tiles_y, s.in.means, s.in.log_scales, s.in.rotations,
      s.in.logit_opacities, s.sh_mode ? s.in.channel_values : nullptr, s.sh_degree, s.mean2d.data(),
      s.conic_opacity.data(), s.depths.data(), s.sh_mode ? s.colors.data() : nullptr,
      s.sh_mode ? s.rgb_clamped.data() : nullptr, s.radii.data(), s.bins.data(), s.touched.data());
  CARF_CUDA_CHECK_LAUNCH("PreprocessKernel");
}

}  // namespace carf::splat::cuda
