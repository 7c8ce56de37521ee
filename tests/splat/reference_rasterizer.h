// A slow, obviously-correct rasterizer for the tests: for every pixel it walks
// all visible Gaussians in (depth, index) order, keeps those whose tile
// rectangle holds the pixel's tile, and composites with std::exp, exactly as
// the Inria reference describes one pixel. No tiles lists, no SIMD, no threads.
#pragma once

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "carf/splat/math/compositing.h"
#include "carf/splat/math/projection.h"
#include "carf/splat/math/sh.h"
#include "carf/splat/rasterizer.h"

namespace carf::splat::testing {

template <typename T>
struct ReferenceOutput {
  std::vector<T> image, depth, alpha;
  std::vector<int> radii;
};

template <typename T>
PinholeView<T> ReferenceView(const RasterCamera& cam) {
  PinholeView<T> v{};
  v.fx = T(cam.fx);
  v.fy = T(cam.fy);
  v.cx = T(cam.cx);
  v.cy = T(cam.cy);
  v.limit_x = T(1.3 * (cam.width / 2.0) / cam.fx);
  v.limit_y = T(1.3 * (cam.height / 2.0) / cam.fy);
  for (int i = 0; i < 9; ++i) v.R[i] = T(cam.cam_from_world_rotation[i]);
  for (int i = 0; i < 3; ++i) v.t[i] = T(cam.cam_from_world_translation[i]);
  for (int j = 0; j < 3; ++j) {
    double c = 0;
    for (int i = 0; i < 3; ++i) c -= cam.cam_from_world_rotation[i * 3 + j] * cam.cam_from_world_translation[i];
    v.center[j] = T(c);
  }
  return v;
}

template <typename T>
ReferenceOutput<T> ReferenceRasterize(const RasterInputs<T>& in, const RasterCamera& cam,
                                      const std::vector<double>& background) {
  const int W = cam.width, H = cam.height, C = in.channels();
  const int tiles_x = (W + 15) / 16, tiles_y = (H + 15) / 16;
  const PinholeView<T> v = ReferenceView<T>(cam);
  const size_t n = in.num_gaussians;
  struct Projected {
    T mean2d[2], conic[3], opacity, depth;
    int rect[4];
    std::vector<T> color;
  };
  std::vector<Projected> proj(n);
  ReferenceOutput<T> out;
  out.radii.assign(n, 0);
  std::vector<size_t> visible;
  const int K = NumShCoeffs(in.sh_degree);
  for (size_t i = 0; i < n; ++i) {
    Projected& g = proj[i];
    T tc[3];
    TransformToCamera(v, in.means + i * 3, tc);
    if (tc[2] <= T(0.2)) continue;
    T qn[4], R[9], s[3], Sigma[9], J[6], Tm[6], cov2[3];
    NormalizeQuaternion(in.rotations + i * 4, qn);
    RotationFromUnitQuaternion(qn, R);
    for (int a = 0; a < 3; ++a) s[a] = std::exp(in.log_scales[i * 3 + a]);
    Covariance3D(s, R, Sigma);
    bool clamped[2];
    EwaJacobian(v, tc, J, clamped);
    ProjectCovariance(v, J, Sigma, Tm, cov2);
    int radius = 0;
    if (!ConicAndRadius(cov2, g.conic, &radius)) continue;
    ProjectMean(v, tc, g.mean2d);
    TileRect(g.mean2d, radius, tiles_x, tiles_y, g.rect, g.rect + 2);
    if ((g.rect[2] - g.rect[0]) * (g.rect[3] - g.rect[1]) == 0) continue;
    g.opacity = T(1) / (T(1) + std::exp(-in.logit_opacities[i]));
    g.depth = tc[2];
    g.color.resize(C);
    if (in.sh) {
      T dir[3], rgb[3];
      bool cl[3];
      ViewDirection(in.means + i * 3, v.center, dir);
      ShToRgb(in.sh_degree, dir, in.sh + i * K * 3, rgb, cl);
      for (int c = 0; c < 3; ++c) g.color[c] = rgb[c];
    } else {
      for (int c = 0; c < C; ++c) g.color[c] = in.features[i * C + c];
    }
    out.radii[i] = radius;
    visible.push_back(i);
  }
  std::stable_sort(visible.begin(), visible.end(), [&](size_t a, size_t b) { return proj[a].depth < proj[b].depth; });
  out.image.assign(static_cast<size_t>(C) * W * H, T(0));
  out.depth.assign(static_cast<size_t>(W) * H, T(0));
  out.alpha.assign(static_cast<size_t>(W) * H, T(0));
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const int tx = x / 16, ty = y / 16;
      T trans = T(1), depth = T(0);
      std::vector<T> acc(C, T(0));
      for (size_t i : visible) {
        const Projected& g = proj[i];
        if (tx < g.rect[0] || tx >= g.rect[2] || ty < g.rect[1] || ty >= g.rect[3]) continue;
        const T dx = g.mean2d[0] - T(x), dy = g.mean2d[1] - T(y);
        const T power = T(-0.5) * (g.conic[0] * dx * dx + g.conic[2] * dy * dy) - g.conic[1] * dx * dy;
        if (power > T(0)) continue;
        const T alpha = std::min(T(0.99), g.opacity * std::exp(power));
        if (alpha < T(1.0 / 255.0)) continue;
        const T test = trans * (T(1) - alpha);
        if (test < T(0.0001)) break;
        for (int c = 0; c < C; ++c) acc[c] += g.color[c] * alpha * trans;
        depth += g.depth * alpha * trans;
        trans = test;
      }
      const size_t pix = static_cast<size_t>(y) * W + x;
      for (int c = 0; c < C; ++c)
        out.image[c * W * H + pix] = acc[c] + trans * (background.empty() ? T(0) : T(background[c]));
      out.depth[pix] = depth;
      out.alpha[pix] = T(1) - trans;
    }
  }
  return out;
}

}  // namespace carf::splat::testing
