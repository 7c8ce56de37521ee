// The whole per-Gaussian preprocessing step of the rasterizer and its
// backward, built from projection.h and sh.h: one definition that the CPU
// backend (cpu/preprocess*.cc, one Gaussian per loop iteration) and the CUDA
// backend (cuda/preprocess*.cu, one Gaussian per thread) both call, so the two
// differ only in how Gaussians map to threads.
#pragma once

#include <cmath>

#include "carf/splat/math/compositing.h"
#include "carf/splat/math/projection.h"
#include "carf/splat/math/sh.h"

namespace carf::splat {

// What the compositing stage needs of one Gaussian.
template <typename T>
struct ProjectedGaussian {
  T mean2d[2];
  T conic[3];
  T opacity;
  T depth;      // camera z
  int radius;   // 0: culled
  int rect[4];  // tile rectangle x0, y0, x1, y1 ([min, max)), the reference's
  // Pixel box x0, y0, x1, y1 ([min, max), clipped to the image) outside which
  // alpha < 1/255 for certain; all zero when the opacity is below 1/255.
  int footprint[4];
};

// The forward's intermediates of one Gaussian up to its 2D covariance,
// shared by ProjectGaussian and its backward (which recomputes them).
template <typename T>
struct GaussianFrame {
  T tc[3];      // camera-frame mean
  T qn[4];      // unit quaternion
  T qnorm;      // the raw quaternion's norm
  T R[9], s[3], Sigma[9], J[6], Tm[6], cov2[3];
  bool clamped[2];  // EWA Jacobian clamps

  // Everything from the camera-frame mean on; call after setting tc.
  CARF_HOST_DEVICE void Project(const PinholeView<T>& view, const T* log_scale, const T* rotation) {
    qnorm = NormalizeQuaternion(rotation, qn);
    RotationFromUnitQuaternion(qn, R);
    for (int a = 0; a < 3; ++a) s[a] = std::exp(log_scale[a]);
    Covariance3D(s, R, Sigma);
    EwaJacobian(view, tc, J, clamped);
    ProjectCovariance(view, J, Sigma, Tm, cov2);
  }
};

// Projects Gaussian (mean, log_scale, rotation, logit_opacity) for the view
// onto a width x height image of tiles_x x tiles_y tiles. Returns false when
// it is culled (behind the near plane, degenerate, or off the tile grid);
// then only `out->radius` (0) is meaningful.
template <typename T>
CARF_HOST_DEVICE inline bool ProjectGaussian(const PinholeView<T>& view, int width, int height, int tiles_x,
                                             int tiles_y, const T* mean, const T* log_scale, const T* rotation,
                                             T logit_opacity, ProjectedGaussian<T>* out) {
  out->radius = 0;
  GaussianFrame<T> f;
  TransformToCamera(view, mean, f.tc);
  if (!(f.tc[2] > T(kNearPlane))) return false;
  f.Project(view, log_scale, rotation);
  const T* cov2 = f.cov2;
  int radius = 0;
  if (!ConicAndRadius(cov2, out->conic, &radius)) return false;
  ProjectMean(view, f.tc, out->mean2d);
  TileRect(out->mean2d, radius, tiles_x, tiles_y, out->rect, out->rect + 2, kTileSize);
  if ((out->rect[2] - out->rect[0]) * (out->rect[3] - out->rect[1]) == 0) return false;
  out->opacity = T(1) / (T(1) + std::exp(-logit_opacity));
  // Pixel box of the alpha >= 1/255 ellipse d^T conic d <= 2 ln(255 opacity),
  // whose half-extents are sqrt(level cov2_xx) and sqrt(level cov2_yy), plus 1 px.
  const T level = T(2) * std::log(out->opacity * T(255));
  if (level > T(0)) {
    const T ex = std::sqrt(level * cov2[0]) + T(1), ey = std::sqrt(level * cov2[2]) + T(1);
    const T lo[2] = {out->mean2d[0] - ex, out->mean2d[1] - ey}, hi[2] = {out->mean2d[0] + ex, out->mean2d[1] + ey};
    const int size[2] = {width, height};
    for (int a = 0; a < 2; ++a) {
      const T l = std::ceil(lo[a] < T(0) ? T(0) : lo[a]);
      const T h = std::floor(hi[a]) + T(1);
      out->footprint[a] = static_cast<int>(l < T(size[a]) ? l : T(size[a]));
      out->footprint[a + 2] = static_cast<int>(h < T(size[a]) ? h : T(size[a]));
      if (out->footprint[a + 2] < out->footprint[a]) out->footprint[a + 2] = out->footprint[a];
    }
  } else {
    out->footprint[0] = out->footprint[1] = out->footprint[2] = out->footprint[3] = 0;
  }
  out->depth = f.tc[2];
  out->radius = radius;
  return true;
}

// The tiles a Gaussian is listed in: those of the reference rectangle that
// meet the pixel footprint (an exact shortcut: every pixel outside skips it).
// Returns false (bins all zero) when there are none.
CARF_HOST_DEVICE inline bool BinRect(const int rect[4], const int footprint[4], int bins[4]) {
  bins[0] = bins[1] = bins[2] = bins[3] = 0;
  if (footprint[2] <= footprint[0] || footprint[3] <= footprint[1]) return false;
  const int f0 = footprint[0] / kTileSize, f1 = footprint[1] / kTileSize;
  const int f2 = (footprint[2] - 1) / kTileSize + 1, f3 = (footprint[3] - 1) / kTileSize + 1;
  const int b0 = rect[0] > f0 ? rect[0] : f0, b1 = rect[1] > f1 ? rect[1] : f1;
  const int b2 = rect[2] < f2 ? rect[2] : f2, b3 = rect[3] < f3 ? rect[3] : f3;
  if (b2 <= b0 || b3 <= b1) return false;
  bins[0] = b0;
  bins[1] = b1;
  bins[2] = b2;
  bins[3] = b3;
  return true;
}

// The RGB colour of an SH Gaussian seen from the view's centre, and which
// channels the +0.5 clamp at 0 cut (the backward passes no gradient there).
template <typename T>
CARF_HOST_DEVICE inline void GaussianColor(const PinholeView<T>& view, int sh_degree, const T* mean, const T* sh,
                                           T rgb[3], bool clamped[3]) {
  T dir[3];
  ViewDirection(mean, view.center, dir);
  ShToRgb(sh_degree, dir, sh, rgb, clamped);
}

// dL/dsh (K x 3 values) from dL/drgb, adding the view direction's share to dmean.
template <typename T>
CARF_HOST_DEVICE inline void GaussianColorBackward(const PinholeView<T>& view, int sh_degree, const T* mean,
                                                   const T* sh, const bool clamped[3], const T drgb[3], T* dsh,
                                                   T dmean[3]) {
  T dir[3];
  const T dist = ViewDirection(mean, view.center, dir);
  ShToRgbBackward(sh_degree, dir, dist, sh, clamped, drgb, dsh, dmean);
}

// Gradients of the compositing stage for one Gaussian, w.r.t. its projected
// quantities (what the tile backward sums over pixels).
template <typename T>
struct ProjectedGradient {
  T mean2d[2];
  T conic[3];
  T opacity;
  T depth;
};

// The chain from the projected gradient to the Gaussian's parameters:
// dmean (adds to what it holds: the SH colour's share), dlog_scale (3),
// drotation (4, w.r.t. the raw quaternion) and dlogit_opacity. Recomputes the
// forward's intermediates.
template <typename T>
CARF_HOST_DEVICE inline void ProjectGaussianBackward(const PinholeView<T>& view, const T* mean, const T* log_scale,
                                                     const T* rotation, T opacity, const ProjectedGradient<T>& g,
                                                     T dmean[3], T dlog_scale[3], T drotation[4],
                                                     T* dlogit_opacity) {
  *dlogit_opacity = g.opacity * opacity * (T(1) - opacity);
  GaussianFrame<T> f;
  TransformToCamera(view, mean, f.tc);
  f.Project(view, log_scale, rotation);
  T dt[3] = {T(0), T(0), g.depth};
  ProjectMeanBackward(view, f.tc, g.mean2d, dt);
  T dcov2[3], dSigma[9], dJ[6];
  ConicBackward(f.cov2, g.conic, dcov2);
  ProjectCovarianceBackward(view, f.Tm, f.Sigma, dcov2, dSigma, dJ);
  EwaJacobianBackward(view, f.tc, f.clamped, dJ, dt);
  for (int j = 0; j < 3; ++j)
    dmean[j] += view.R[0 * 3 + j] * dt[0] + view.R[1 * 3 + j] * dt[1] + view.R[2 * 3 + j] * dt[2];
  T ds[3], dR[9], dq[4];
  Covariance3DBackward(f.s, f.R, dSigma, ds, dR);
  for (int a = 0; a < 3; ++a) dlog_scale[a] = ds[a] * f.s[a];
  RotationFromUnitQuaternionBackward(f.qn, dR, dq);
  NormalizeQuaternionBackward(f.qn, f.qnorm, dq, drotation);
}

}  // namespace carf::splat
