// Finite-difference checking of the rasterizer's backward in double precision.
// The loss is a fixed random linear function of every output (image, depth,
// alpha), so dL/doutput is that function's weights. Relative errors are taken
// above an absolute floor of 1e-7, ten times the round-off of the differences. A parameter whose central
// differences with steps h and 2h disagree sits on a discontinuity of the
// rasterizer (a pixel crossing alpha = 1/255, a tile rectangle change) and is
// counted as skipped instead of compared.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "carf/splat/rasterizer.h"
#include "test_scenes.h"

namespace carf::splat::testing {

struct LossWeights {
  std::vector<double> image, depth, alpha;
  LossWeights(int C, int W, int H, unsigned seed, bool use_depth = true, bool use_alpha = true) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    image.resize(static_cast<size_t>(C) * W * H);
    for (double& v : image) v = u(rng);
    if (use_depth) {
      depth.resize(static_cast<size_t>(W) * H);
      for (double& v : depth) v = 0.3 * u(rng);
    }
    if (use_alpha) {
      alpha.resize(static_cast<size_t>(W) * H);
      for (double& v : alpha) v = u(rng);
    }
  }
  RasterOutputGrads<double> Grads() const {
    return {image.data(), depth.empty() ? nullptr : depth.data(), alpha.empty() ? nullptr : alpha.data()};
  }
};

inline double Dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < b.size(); ++i) s += a[i] * b[i];
  return s;
}

inline double Loss(const RasterInputs<double>& in, const RasterCamera& cam, const RasterOptions& opt,
                   const LossWeights& w) {
  RasterContext<double> ctx;
  RasterOutput<double> out;
  RasterizeForward(in, cam, opt, &ctx, &out);
  double l = Dot(out.image, w.image);
  if (!w.depth.empty()) l += Dot(out.depth, w.depth);
  if (!w.alpha.empty()) l += Dot(out.alpha, w.alpha);
  return l;
}

struct CheckStats {
  int compared = 0, skipped = 0, failed = 0;
  double max_rel = 0;
};

// Compares analytic[i] with central differences of `loss` in *param[i] for i
// in `indices`. `name` labels failures.
inline void CheckParameter(const std::string& name, std::vector<double>* param, const std::vector<double>& analytic,
                           const std::vector<size_t>& indices, const std::function<double()>& loss, double floor,
                           CheckStats* stats, double h = 1e-5) {
  for (size_t i : indices) {
    const double orig = (*param)[i];
    auto fd = [&](double step) {
      (*param)[i] = orig + step;
      const double lp = loss();
      (*param)[i] = orig - step;
      const double lm = loss();
      (*param)[i] = orig;
      return (lp - lm) / (2 * step);
    };
    const double f1 = fd(h), f2 = fd(2 * h);
    // Round-off of the double loss over h: about 1e-9 here, so a 1e-8 floor.
    const double noise = 1e-8;
    const double scale = std::max({std::abs(f1), std::abs(f2), floor, noise});
    if (std::abs(f1 - f2) > 1e-4 * scale + noise) {
      ++stats->skipped;
      continue;
    }
    ++stats->compared;
    const double a = analytic[i];
    const double rel = std::abs(a - f1) / std::max({std::abs(a), std::abs(f1), floor, 10 * noise});
    stats->max_rel = std::max(stats->max_rel, rel);
    if (rel >= 1e-3) {
      ++stats->failed;
      ADD_FAILURE() << name << "[" << i << "]: analytic " << a << " vs finite difference " << f1 << " (rel " << rel
                    << ")";
    }
  }
}

inline std::vector<size_t> AllIndices(size_t n) {
  std::vector<size_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

inline double MaxAbs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

}  // namespace carf::splat::testing
