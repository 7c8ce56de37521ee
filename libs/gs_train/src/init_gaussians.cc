#include "carf/gs_train/init_gaussians.h"

#include <algorithm>
#include <cmath>

#include <flann/flann.hpp>

#include "carf/core/error.h"

namespace carf::gs_train {

namespace {
constexpr double kShC0 = 0.28209479177387814;
constexpr float kMinSquaredDistance = 1e-7f;
}  // namespace

std::vector<float> MeanSquaredKnnDistance(const std::vector<float>& xyz, int k) {
  CARF_ASSERT(xyz.size() % 3 == 0 && k > 0);
  const size_t n = xyz.size() / 3;
  std::vector<float> out(n, 0.0f);
  if (n < 2) return out;
  const int kq = static_cast<int>(std::min<size_t>(static_cast<size_t>(k) + 1, n));  // +1: the point itself
  std::vector<float> data = xyz;
  flann::Matrix<float> points(data.data(), n, 3);
  flann::Index<flann::L2_Simple<float>> index(points, flann::KDTreeSingleIndexParams(10));
  index.buildIndex();
  std::vector<int> indices(n * kq);
  std::vector<float> dists(n * kq);
  flann::Matrix<int> mi(indices.data(), n, kq);
  flann::Matrix<float> md(dists.data(), n, kq);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED);  // exact
  params.cores = 1;
  index.knnSearch(points, mi, md, kq, params);
  for (size_t i = 0; i < n; ++i) {
    // Drop the point itself (distance 0); duplicates of it count as neighbours.
    double sum = 0;
    int count = 0;
    bool self_skipped = false;
    for (int j = 0; j < kq; ++j) {
      if (!self_skipped && indices[i * kq + j] == static_cast<int>(i)) {
        self_skipped = true;
        continue;
      }
      if (count == kq - 1) break;
      sum += dists[i * kq + j];
      ++count;
    }
    out[i] = count > 0 ? static_cast<float>(sum / count) : 0.0f;
  }
  return out;
}

splat::GaussianSet GaussiansFromPoints(const std::vector<float>& xyz, const std::vector<float>& rgb,
                                       const InitOptions& options) {
  CARF_ASSERT(xyz.size() == rgb.size() && xyz.size() % 3 == 0);
  if (!(options.initial_opacity > 0 && options.initial_opacity < 1)) {
    ThrowInput("initial opacity must be in (0, 1) (got {})", options.initial_opacity);
  }
  const size_t n = xyz.size() / 3;
  splat::GaussianSet g;
  g.sh_degree = 0;
  g.Resize(n);
  g.means = xyz;
  const std::vector<float> d2 = MeanSquaredKnnDistance(xyz, 3);
  const float logit = static_cast<float>(std::log(options.initial_opacity / (1 - options.initial_opacity)));
  for (size_t i = 0; i < n; ++i) {
    const float log_scale = 0.5f * std::log(std::max(d2[i], kMinSquaredDistance));
    for (int a = 0; a < 3; ++a) g.log_scales[i * 3 + a] = log_scale;
    g.rotations[i * 4 + 0] = 1.0f;
    g.rotations[i * 4 + 1] = g.rotations[i * 4 + 2] = g.rotations[i * 4 + 3] = 0.0f;
    g.logit_opacities[i] = logit;
    for (int c = 0; c < 3; ++c) g.sh[i * 3 + c] = static_cast<float>((rgb[i * 3 + c] - 0.5) / kShC0);
  }
  return g;
}

splat::GaussianSet InitialGaussians(const colmap::Reconstruction& model, const Eigen::Vector3d& center,
                                    double extent, const InitOptions& options, fitting::Rng* rng, bool* used_random) {
  std::vector<float> xyz, rgb;
  if (model.points3D.size() >= options.min_points && !model.points3D.empty()) {
    *used_random = false;
    for (const auto& [id, p] : model.points3D) {
      for (int a = 0; a < 3; ++a) {
        xyz.push_back(static_cast<float>(p.xyz[a]));
        rgb.push_back(p.rgb[a] / 255.0f);
      }
    }
  } else {
    *used_random = true;
    if (options.random_points == 0) ThrowInput("random initial cloud of 0 points");
    for (size_t i = 0; i < options.random_points; ++i) {
      for (int a = 0; a < 3; ++a) xyz.push_back(static_cast<float>(center[a] + (2 * fitting::Uniform01(*rng) - 1) * extent));
      for (int a = 0; a < 3; ++a) rgb.push_back(static_cast<float>(fitting::Uniform01(*rng)));
    }
  }
  return GaussiansFromPoints(xyz, rgb, options);
}

}  // namespace carf::gs_train
