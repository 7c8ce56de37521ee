// Seeded random scenes for the rasterizer tests.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "carf/splat/gaussians.h"
#include "carf/splat/raster_camera.h"
#include "carf/splat/rasterizer.h"

namespace carf::splat::testing {

// A camera looking down +Z from the origin, slightly rotated so that no axis
// is special; principal point off-centre.
inline RasterCamera TestCamera(int width, int height, double focal = 0.0) {
  RasterCamera c;
  c.width = width;
  c.height = height;
  c.fx = focal > 0 ? focal : 0.9 * width;
  c.fy = c.fx * 1.05;
  c.cx = 0.5 * width + 1.3;
  c.cy = 0.5 * height - 0.7;
  // Small rotation about a tilted axis.
  const double a = 0.05, ax[3] = {0.3, -0.5, 0.8};
  const double nrm = std::sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
  const double x = ax[0] / nrm, y = ax[1] / nrm, z = ax[2] / nrm, s = std::sin(a), co = std::cos(a), t = 1 - co;
  c.cam_from_world_rotation = {t * x * x + co,     t * x * y - s * z, t * x * z + s * y,
                               t * x * y + s * z, t * y * y + co,     t * y * z - s * x,
                               t * x * z - s * y, t * y * z + s * x, t * z * z + co};
  c.cam_from_world_translation = {0.05, -0.03, 0.1};
  return c;
}

// World point of a camera-frame point: x_w = R^T (x_c - t).
inline void WorldFromCamera(const RasterCamera& cam, const double xc[3], float out[3]) {
  const auto& R = cam.cam_from_world_rotation;
  const auto& t = cam.cam_from_world_translation;
  for (int j = 0; j < 3; ++j) {
    double w = 0;
    for (int k = 0; k < 3; ++k) w += R[k * 3 + j] * (xc[k] - t[k]);
    out[j] = static_cast<float>(w);
  }
}

struct SceneOptions {
  int num = 100;
  int sh_degree = 3;
  int num_extra = 0;
  double min_depth = 2.0, max_depth = 6.0;
  double spread = 0.8;  // |x|,|y| <= spread * z * (W/2)/fx
  double min_log_scale = -3.5, max_log_scale = -1.5;
  double min_opacity = 0.05, max_opacity = 0.95;
  double sh_rest = 0.3;  // magnitude of higher SH bands
};

inline GaussianSet RandomScene(const RasterCamera& cam, const SceneOptions& o, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto uni = [&](double a, double b) { return a + (b - a) * u01(rng); };
  std::normal_distribution<double> normal(0.0, 1.0);
  GaussianSet g;
  g.sh_degree = o.sh_degree;
  g.num_extra = o.num_extra;
  g.Resize(o.num);
  const int K = g.num_sh_coeffs();
  // World points: sampled in camera space and mapped back.
  for (int i = 0; i < o.num; ++i) {
    const double z = uni(o.min_depth, o.max_depth);
    const double xc[3] = {uni(-1, 1) * o.spread * z * 0.5 * cam.width / cam.fx,
                          uni(-1, 1) * o.spread * z * 0.5 * cam.height / cam.fy, z};
    WorldFromCamera(cam, xc, &g.means[i * 3]);
    for (int a = 0; a < 3; ++a) g.log_scales[i * 3 + a] = static_cast<float>(uni(o.min_log_scale, o.max_log_scale));
    double q[4], n2 = 0;
    for (double& v : q) {
      v = normal(rng);
      n2 += v * v;
    }
    for (int a = 0; a < 4; ++a) g.rotations[i * 4 + a] = static_cast<float>(q[a] / std::sqrt(n2));
    const double op = uni(o.min_opacity, o.max_opacity);
    g.logit_opacities[i] = static_cast<float>(std::log(op / (1 - op)));
    for (int c = 0; c < 3; ++c) g.sh[(i * K) * 3 + c] = static_cast<float>(uni(-0.5, 1.5));
    for (int k = 1; k < K; ++k)
      for (int c = 0; c < 3; ++c) g.sh[(i * K + k) * 3 + c] = static_cast<float>(uni(-1, 1) * o.sh_rest);
    for (int e = 0; e < o.num_extra; ++e) g.extra[i * o.num_extra + e] = static_cast<float>(uni(-2, 2));
  }
  return g;
}

// The same set's parameters in double precision, with views.
struct DoubleScene {
  std::vector<double> means, log_scales, rotations, logit_opacities, sh, features;
  int sh_degree = 0, num_features = 0;
  size_t n = 0;
  explicit DoubleScene(const GaussianSet& g)
      : means(g.means.begin(), g.means.end()),
        log_scales(g.log_scales.begin(), g.log_scales.end()),
        rotations(g.rotations.begin(), g.rotations.end()),
        logit_opacities(g.logit_opacities.begin(), g.logit_opacities.end()),
        sh(g.sh.begin(), g.sh.end()),
        features(g.extra.begin(), g.extra.end()),
        sh_degree(g.sh_degree),
        num_features(g.num_extra),
        n(g.size()) {}
  RasterInputs<double> Inputs(bool use_sh) const {
    RasterInputs<double> in;
    in.num_gaussians = n;
    in.means = means.data();
    in.log_scales = log_scales.data();
    in.rotations = rotations.data();
    in.logit_opacities = logit_opacities.data();
    if (use_sh) {
      in.sh = sh.data();
      in.sh_degree = sh_degree;
    } else {
      in.features = features.data();
      in.num_features = num_features;
    }
    return in;
  }
};

}  // namespace carf::splat::testing
