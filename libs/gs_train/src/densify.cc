#include "carf/gs_train/densify.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Geometry>

#include "carf/core/error.h"

namespace carf::gs_train {

namespace {

// Per-Gaussian width of each parameter array, in ParamGroup order.
std::array<size_t, kNumParamGroups> GroupWidths(const splat::GaussianSet& g) {
  return {3, 3, 4, 1, static_cast<size_t>(g.num_sh_coeffs()) * 3};
}

std::array<std::vector<float>*, kNumParamGroups> GroupArrays(splat::GaussianSet* g) {
  return {&g->means, &g->log_scales, &g->rotations, &g->logit_opacities, &g->sh};
}

template <typename V>
V Gather(const V& in, size_t width, const std::vector<size_t>& sources, const std::vector<bool>* fresh) {
  V out(sources.size() * width);
  for (size_t j = 0; j < sources.size(); ++j) {
    if (fresh && (*fresh)[j]) continue;  // zero-initialised
    std::copy_n(in.begin() + sources[j] * width, width, out.begin() + j * width);
  }
  return out;
}

float MaxScale(const splat::GaussianSet& g, size_t i) {
  return std::exp(std::max({g.log_scales[i * 3], g.log_scales[i * 3 + 1], g.log_scales[i * 3 + 2]}));
}

std::vector<bool> PruneMask(const DensifyOptions& o, double extent, bool prune_big, const splat::GaussianSet& g,
                            const DensifyStats& stats) {
  std::vector<bool> prune(g.size(), false);
  for (size_t i = 0; i < g.size(); ++i) {
    const double opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(g.logit_opacities[i])));
    bool p = opacity < o.min_opacity;
    if (prune_big) {
      if (MaxScale(g, i) > o.max_world_scale * extent) p = true;
      if (o.max_screen_radius > 0 && i < stats.max_radii.size() && stats.max_radii[i] > o.max_screen_radius) p = true;
    }
    prune[i] = p;
  }
  return prune;
}

size_t ApplyPrune(const std::vector<bool>& prune, splat::GaussianSet* g, AdamState* adam, DensifyStats* stats) {
  std::vector<size_t> keep;
  for (size_t i = 0; i < prune.size(); ++i) {
    if (!prune[i]) keep.push_back(i);
  }
  const size_t removed = prune.size() - keep.size();
  if (removed > 0) ReindexGaussians(keep, std::vector<bool>(keep.size(), false), g, adam, stats);
  return removed;
}

}  // namespace

void DensifyStats::Reset(size_t n) {
  grad_accum.assign(n, 0.0f);
  denom.assign(n, 0);
  max_radii.assign(n, 0.0f);
}

void DensifyStats::Accumulate(const std::vector<float>& grad_means2d, const std::vector<int>& radii, int width,
                              int height) {
  CARF_ASSERT(radii.size() == denom.size() && grad_means2d.size() == 2 * radii.size());
  const float hw = 0.5f * width, hh = 0.5f * height;
  for (size_t i = 0; i < radii.size(); ++i) {
    if (radii[i] <= 0) continue;
    const float gx = grad_means2d[2 * i] * hw, gy = grad_means2d[2 * i + 1] * hh;
    grad_accum[i] += std::sqrt(gx * gx + gy * gy);
    denom[i] += 1;
    max_radii[i] = std::max(max_radii[i], static_cast<float>(radii[i]));
  }
}

void ReindexGaussians(const std::vector<size_t>& sources, const std::vector<bool>& fresh,
                      splat::GaussianSet* g, AdamState* adam, DensifyStats* stats) {
  CARF_ASSERT(sources.size() == fresh.size());
  const auto widths = GroupWidths(*g);
  const auto arrays = GroupArrays(g);
  for (size_t s : sources) CARF_ASSERT(s < g->size());
  for (int k = 0; k < kNumParamGroups; ++k) {
    *arrays[k] = Gather(*arrays[k], widths[k], sources, nullptr);
    fitting::AdamMoments& mo = adam->groups[k];
    mo.m = Gather(mo.m, widths[k], sources, &fresh);
    mo.v = Gather(mo.v, widths[k], sources, &fresh);
  }
  if (g->num_extra > 0) g->extra = Gather(g->extra, g->num_extra, sources, nullptr);
  stats->grad_accum = Gather(stats->grad_accum, 1, sources, &fresh);
  stats->denom = Gather(stats->denom, 1, sources, &fresh);
  stats->max_radii = Gather(stats->max_radii, 1, sources, &fresh);
}

DensifyResult DensifyAndPrune(const DensifyOptions& o, double extent, bool prune_big, fitting::Rng* rng,
                              splat::GaussianSet* g, AdamState* adam, DensifyStats* stats) {
  DensifyResult result;
  const size_t n0 = g->size();
  result.before = n0;
  std::vector<float> grads(n0, 0.0f);
  for (size_t i = 0; i < n0; ++i) {
    if (stats->denom[i] > 0) grads[i] = stats->grad_accum[i] / static_cast<float>(stats->denom[i]);
  }
  // Candidates by decreasing gradient so that a cap keeps the strongest.
  std::vector<size_t> candidates;
  for (size_t i = 0; i < n0; ++i) {
    if (grads[i] >= o.grad_threshold) candidates.push_back(i);
  }
  std::stable_sort(candidates.begin(), candidates.end(), [&](size_t a, size_t b) { return grads[a] > grads[b]; });
  size_t budget = SIZE_MAX;
  if (o.max_gaussians > 0) budget = o.max_gaussians > n0 ? o.max_gaussians - n0 : 0;
  const size_t extra_per_split = static_cast<size_t>(o.split_children - 1);
  std::vector<size_t> clones, splits;
  for (size_t i : candidates) {
    const bool small = MaxScale(*g, i) <= o.percent_dense * extent;
    const size_t cost = small ? 1 : extra_per_split;
    if (cost > budget) continue;
    budget -= cost;
    (small ? clones : splits).push_back(i);
  }
  std::sort(clones.begin(), clones.end());
  std::sort(splits.begin(), splits.end());
  // New layout: survivors (all but split parents) in order, then clones, then
  // split children -- the reference's order after its prune of the parents.
  std::vector<bool> is_split(n0, false);
  for (size_t i : splits) is_split[i] = true;
  std::vector<size_t> sources;
  std::vector<bool> fresh;
  for (size_t i = 0; i < n0; ++i) {
    if (!is_split[i]) {
      sources.push_back(i);
      fresh.push_back(false);
    }
  }
  for (size_t i : clones) {
    sources.push_back(i);
    fresh.push_back(true);
  }
  const size_t first_child = sources.size();
  for (size_t i : splits) {
    for (int c = 0; c < o.split_children; ++c) {
      sources.push_back(i);
      fresh.push_back(true);
    }
  }
  // Children positions are sampled from the parent before reindexing.
  std::vector<float> child_means;
  std::vector<float> child_log_scales;
  const float log_div = static_cast<float>(std::log(o.split_scale_divisor));
  for (size_t i : splits) {
    Eigen::Quaternionf q(g->rotations[i * 4], g->rotations[i * 4 + 1], g->rotations[i * 4 + 2],
                         g->rotations[i * 4 + 3]);
    q.normalize();
    const Eigen::Matrix3f r = q.toRotationMatrix();
    const Eigen::Vector3f s(std::exp(g->log_scales[i * 3]), std::exp(g->log_scales[i * 3 + 1]),
                            std::exp(g->log_scales[i * 3 + 2]));
    const Eigen::Vector3f mu(g->means[i * 3], g->means[i * 3 + 1], g->means[i * 3 + 2]);
    for (int c = 0; c < o.split_children; ++c) {
      Eigen::Vector3f sample;
      for (int a = 0; a < 3; ++a) sample[a] = static_cast<float>(fitting::StandardNormal(*rng)) * s[a];
      const Eigen::Vector3f p = r * sample + mu;
      for (int a = 0; a < 3; ++a) {
        child_means.push_back(p[a]);
        child_log_scales.push_back(g->log_scales[i * 3 + a] - log_div);
      }
    }
  }
  ReindexGaussians(sources, fresh, g, adam, stats);
  std::copy(child_means.begin(), child_means.end(), g->means.begin() + first_child * 3);
  std::copy(child_log_scales.begin(), child_log_scales.end(), g->log_scales.begin() + first_child * 3);
  result.cloned = clones.size();
  result.split = splits.size();
  result.pruned = ApplyPrune(PruneMask(o, extent, prune_big, *g, *stats), g, adam, stats);
  stats->Reset(g->size());
  result.after = g->size();
  return result;
}

size_t Prune(const DensifyOptions& o, double extent, bool prune_big, splat::GaussianSet* g, AdamState* adam,
             DensifyStats* stats) {
  return ApplyPrune(PruneMask(o, extent, prune_big, *g, *stats), g, adam, stats);
}

void ResetOpacities(double max_opacity, splat::GaussianSet* g, AdamState* adam) {
  const float max_logit = static_cast<float>(std::log(max_opacity / (1 - max_opacity)));
  for (float& l : g->logit_opacities) l = std::min(l, max_logit);
  fitting::AdamMoments& mo = (*adam)[ParamGroup::kLogitOpacities];
  std::fill(mo.m.begin(), mo.m.end(), 0.0f);
  std::fill(mo.v.begin(), mo.v.end(), 0.0f);
}

void InitAdamState(const splat::GaussianSet& g, AdamState* adam) {
  const auto widths = GroupWidths(g);
  for (int k = 0; k < kNumParamGroups; ++k) {
    adam->groups[k].m.assign(g.size() * widths[k], 0.0f);
    adam->groups[k].v.assign(g.size() * widths[k], 0.0f);
    adam->groups[k].step = 0;
  }
}

void RaiseShDegree(splat::GaussianSet* g, AdamState* adam) {
  if (g->sh_degree >= 3) return;
  const size_t k_old = static_cast<size_t>(g->num_sh_coeffs()) * 3;
  const size_t k_new = static_cast<size_t>((g->sh_degree + 2) * (g->sh_degree + 2)) * 3;
  auto widen = [&](std::vector<float>& v) {
    std::vector<float> out(g->size() * k_new, 0.0f);
    for (size_t i = 0; i < g->size(); ++i) std::copy_n(v.begin() + i * k_old, k_old, out.begin() + i * k_new);
    v.swap(out);
  };
  widen(g->sh);
  fitting::AdamMoments& mo = (*adam)[ParamGroup::kSh];
  widen(mo.m);
  widen(mo.v);
  g->sh_degree += 1;
}

}  // namespace carf::gs_train
