// The benchmark scenes of the rasterizer benchmarks (bench_raster.cc on the
// CPU, bench_raster_cuda.cc on the GPU): the same seeded scenes, cameras and
// pixel gradients, so that their rows compare.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "carf/splat/gaussians.h"
#include "carf/splat/raster_camera.h"

namespace carf::splat::bench {

// The fixed pseudo-random dL/dpixel of every measurement: n values in [-1, 1).
inline std::vector<float> PixelGradients(size_t n) {
  std::vector<float> v(n);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  for (float& x : v) x = u(rng);
  return v;
}

// Square images of `size`, or width x height with the focal length of the
// height (the same vertical field of view; pair with BenchScene's aspect).
inline RasterCamera BenchCamera(int size, int height = 0) {
  RasterCamera c;
  c.width = size;
  c.height = height > 0 ? height : size;
  c.fx = c.fy = 0.8 * c.height;  // about 64 degrees vertical field of view
  c.cx = 0.5 * c.width;
  c.cy = 0.5 * c.height;
  return c;
}

// footprint_sigma: the 30 px^2 is the area of the k-sigma ellipse (1 = the
// targets' reading used for the main table; 3 = the splat's drawn extent).
// aspect: the box's x extent over its y extent (width / height of the image).
inline GaussianSet BenchScene(int n, unsigned seed, double footprint_sigma = 1.0, float aspect = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  GaussianSet g;
  g.sh_degree = 3;
  g.num_extra = 1;
  g.Resize(n);
  // Box: z in [3, 8], |x|, |y| <= 0.55 z_min (inside the view at every depth).
  // At 512 px, f = 409.6: a Gaussian with sigma s at depth z covers
  // pi (f s / z)^2 px^2 at 1 sigma; median depth 5.5 -> s = 0.0413 for 30 px^2.
  const float s_median = std::sqrt(30.0f / 3.14159265f) * 5.5f / 409.6f / static_cast<float>(footprint_sigma);
  for (int i = 0; i < n; ++i) {
    g.means[i * 3 + 0] = (u(rng) * 2 - 1) * 1.65f * aspect;
    g.means[i * 3 + 1] = (u(rng) * 2 - 1) * 1.65f;
    g.means[i * 3 + 2] = 3.0f + 5.0f * u(rng);
    // Anisotropic: per-axis factors around the median, geometric mean 1.
    const float a = std::exp(0.4f * normal(rng)), b = std::exp(0.4f * normal(rng));
    g.log_scales[i * 3 + 0] = std::log(s_median * a);
    g.log_scales[i * 3 + 1] = std::log(s_median * b);
    g.log_scales[i * 3 + 2] = std::log(s_median / std::sqrt(a * b));
    float q[4], n2 = 0;
    for (float& v : q) {
      v = normal(rng);
      n2 += v * v;
    }
    for (int k = 0; k < 4; ++k) g.rotations[i * 4 + k] = q[k] / std::sqrt(n2);
    const float op = 0.05f + 0.9f * u(rng);
    g.logit_opacities[i] = std::log(op / (1 - op));
    for (int k = 0; k < 48; ++k) g.sh[i * 48 + k] = (k < 3 ? 1.0f : 0.2f) * (u(rng) * 2 - 1);
    g.extra[i] = u(rng) * 4 - 2;
  }
  return g;
}

inline double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace carf::splat::bench
