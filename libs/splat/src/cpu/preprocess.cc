// Per-Gaussian projection. Work maps to threads as contiguous chunks of
// Gaussians; each Gaussian writes only its own slots of the context, so there
// are no hazards.
#include <cmath>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/compositing.h"
#include "carf/splat/math/sh.h"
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
      const T* p = in.means + i * 3;
      T tc[3];
      TransformToCamera(view, p, tc);
      if (!(tc[2] > T(kNearPlane))) continue;
      T qn[4], R[9], s[3], Sigma[9], J[6], Tm[6], cov2[3], conic[3];
      NormalizeQuaternion(in.rotations + i * 4, qn);
      RotationFromUnitQuaternion(qn, R);
      for (int a = 0; a < 3; ++a) s[a] = std::exp(in.log_scales[i * 3 + a]);
      Covariance3D(s, R, Sigma);
      bool clamped[2];
      EwaJacobian(view, tc, J, clamped);
      ProjectCovariance(view, J, Sigma, Tm, cov2);
      int radius = 0;
      if (!ConicAndRadius(cov2, conic, &radius)) continue;
      T m2[2];
      ProjectMean(view, tc, m2);
      int* rect = &ctx->rects[i * 4];
      TileRect(m2, radius, ctx->tiles_x, ctx->tiles_y, rect, rect + 2, kTileSize);
      if ((rect[2] - rect[0]) * (rect[3] - rect[1]) == 0) continue;
      if (sh_mode) {
        T dir[3];
        ViewDirection(p, view.center, dir);
        bool cl[3];
        ShToRgb(in.sh_degree, dir, in.sh + i * K * 3, &ctx->colors[i * 3], cl);
        for (int c = 0; c < 3; ++c) ctx->rgb_clamped[i * 3 + c] = cl[c] ? 1 : 0;
      }
      ctx->mean2d[i * 2] = m2[0];
      ctx->mean2d[i * 2 + 1] = m2[1];
      T* co = &ctx->conic_opacity[i * 4];
      co[0] = conic[0];
      co[1] = conic[1];
      co[2] = conic[2];
      co[3] = T(1) / (T(1) + std::exp(-in.logit_opacities[i]));
      // Pixel box of the alpha >= 1/255 ellipse (see footprints in rasterizer.h).
      int* fp = &ctx->footprints[i * 4];
      const T level = T(2) * std::log(co[3] * T(255));
      if (level > T(0)) {
        const T ex = std::sqrt(level * cov2[0]) + T(1), ey = std::sqrt(level * cov2[2]) + T(1);
        const T lo[2] = {m2[0] - ex, m2[1] - ey}, hi[2] = {m2[0] + ex, m2[1] + ey};
        const int size[2] = {ctx->width, ctx->height};
        for (int a = 0; a < 2; ++a) {
          const T l = std::ceil(lo[a] < T(0) ? T(0) : lo[a]);
          const T h = std::floor(hi[a]) + T(1);
          fp[a] = static_cast<int>(l < T(size[a]) ? l : T(size[a]));
          fp[a + 2] = static_cast<int>(h < T(size[a]) ? h : T(size[a]));
          if (fp[a + 2] < fp[a]) fp[a + 2] = fp[a];
        }
      } else {
        fp[0] = fp[1] = fp[2] = fp[3] = 0;
      }
      ctx->depths[i] = tc[2];
      ctx->radii[i] = radius;
    }
  }, 256);
}

template PinholeView<float> MakeView<float>(const RasterCamera&);
template PinholeView<double> MakeView<double>(const RasterCamera&);
template void PreprocessCpu<float>(const RasterInputs<float>&, RasterContext<float>*);
template void PreprocessCpu<double>(const RasterInputs<double>&, RasterContext<double>*);

}  // namespace carf::splat::cpu
