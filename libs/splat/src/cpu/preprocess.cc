// Per-Gaussian projection (math/gaussian_preprocess.h). Work maps to threads
// as contiguous chunks of Gaussians; each Gaussian writes only its own slots
// of the context, so there are no hazards.
#include <cmath>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/gaussian_preprocess.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat::cpu {

template <typename T>
PinholeView<T> MakeView(const RasterCamera& camera) {
  PinholeView<T> v{};
  v.fx = T(camera.fx);
  v.fy = T(camera.fy);
  v.cx = T(camera.cx);
  v.cy = T(camera.cy);
  v.limit_x = T(kFrustumClampFactor * 0.5 * camera.width / camera.fx);
  v.limit_y = T(kFrustumClampFactor * 0.5 * camera.height / camera.fy);
  for (int i = 0; i < 9; ++i) v.R[i] = T(camera.cam_from_world_rotation[i]);
  for (int i = 0; i < 3; ++i) v.t[i] = T(camera.cam_from_world_translation[i]);
  // centre = -R^T t, computed in double.
  const auto& R = camera.cam_from_world_rotation;
  const auto& t = camera.cam_from_world_translation;
  for (int j = 0; j < 3; ++j) v.center[j] = T(-(R[0 * 3 + j] * t[0] + R[1 * 3 + j] * t[1] + R[2 * 3 + j] * t[2]));
  return v;
}

template <typename T>
void PreprocessCpu(const RasterInputs<T>& in, RasterContext<T>* ctx) {
  const size_t n = in.num_gaussians;
  const bool sh_mode = in.sh != nullptr;
  ctx->mean2d.resize(n * 2);
  ctx->conic_opacity.resize(n * 4);
  ctx->depths.resize(n);
  ctx->radii.assign(n, 0);
  ctx->rects.resize(n * 4);
  ctx->footprints.resize(n * 4);
  if (sh_mode) {
    ctx->colors.resize(n * 3);
    ctx->rgb_clamped.resize(n * 3);
  }
  const PinholeView<T>& view = ctx->view;
  const int K = NumShCoeffs(in.sh_degree);
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t i = b; i < e; ++i) {
      ProjectedGaussian<T> pg;
      if (!ProjectGaussian(view, ctx->width, ctx->height, ctx->tiles_x, ctx->tiles_y, in.means + i * 3,
                           in.log_scales + i * 3, in.rotations + i * 4, in.logit_opacities[i], &pg))
        continue;
      if (sh_mode) {
        bool cl[3];
        GaussianColor(view, in.sh_degree, in.means + i * 3, in.sh + i * K * 3, &ctx->colors[i * 3], cl);
        for (int c = 0; c < 3; ++c) ctx->rgb_clamped[i * 3 + c] = cl[c] ? 1 : 0;
      }
      ctx->mean2d[i * 2] = pg.mean2d[0];
      ctx->mean2d[i * 2 + 1] = pg.mean2d[1];
      T* co = &ctx->conic_opacity[i * 4];
      for (int a = 0; a < 3; ++a) co[a] = pg.conic[a];
      co[3] = pg.opacity;
      for (int a = 0; a < 4; ++a) {
        ctx->rects[i * 4 + a] = pg.rect[a];
        ctx->footprints[i * 4 + a] = pg.footprint[a];
      }
      ctx->depths[i] = pg.depth;
      ctx->radii[i] = pg.radius;
    }
  }, 256);
}

template PinholeView<float> MakeView<float>(const RasterCamera&);
template PinholeView<double> MakeView<double>(const RasterCamera&);
template void PreprocessCpu<float>(const RasterInputs<float>&, RasterContext<float>*);
template void PreprocessCpu<double>(const RasterInputs<double>&, RasterContext<double>*);

}  // namespace carf::splat::cpu
