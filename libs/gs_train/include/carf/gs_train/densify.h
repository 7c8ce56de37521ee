// Adaptive density control of the 3DGS paper (the Inria reference's
// densify_and_prune / reset_opacity), as functions over the parameters, the
// optimiser state and the densification statistics. Every change of the set
// goes through ReindexGaussians, which moves parameters, Adam moments and
// statistics together.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "carf/fitting/random.h"
#include "carf/gs_train/param_groups.h"
#include "carf/splat/gaussians.h"

namespace carf::gs_train {

// Per-Gaussian statistics gathered between densification steps.
struct DensifyStats {
  std::vector<float> grad_accum;  // sum over visible steps of |dL/dmean2d| in NDC units
  std::vector<int32_t> denom;     // number of steps the Gaussian was visible
  std::vector<float> max_radii;   // largest screen radius (pixels) seen

  void Reset(size_t n);
  // Adds one view's statistics: for radii[i] > 0, accumulates the norm of
  // grad_means2d (pixels) times (width / 2, height / 2) -- the reference's
  // NDC-unit gradient -- and raises max_radii.
  void Accumulate(const std::vector<float>& grad_means2d, const std::vector<int>& radii, int width, int height);
};

struct DensifyOptions {
  double grad_threshold = 2e-4;   // mean NDC-unit 2D gradient norm that triggers clone/split
  double percent_dense = 0.01;    // clone when max scale <= this x extent, else split
  double split_scale_divisor = 1.6;  // split children get scale / (0.8 x 2)
  int split_children = 2;
  double min_opacity = 0.005;     // prune below
  // Prune when max scale > this x extent (applied when `prune_big` is set).
  double max_world_scale = 0.1;
  // Prune when the max screen radius exceeds this many pixels (0 = off). The
  // reference passes 20 but resets its radii before the test, so the test
  // never fires there; off by default to match its behaviour.
  double max_screen_radius = 0.0;
  size_t max_gaussians = 0;       // cap on the set's size after densification (0 = none)
};

struct DensifyResult {
  size_t cloned = 0, split = 0, pruned = 0, before = 0, after = 0;
};

// Rebuilds the set so that new entry j copies old entry sources[j]: its
// parameters, statistics and Adam moments (zero moments and statistics when
// fresh[j] is set, as the reference gives new Gaussians fresh optimiser state).
void ReindexGaussians(const std::vector<size_t>& sources, const std::vector<bool>& fresh,
                      splat::GaussianSet* gaussians, AdamState* adam, DensifyStats* stats);

// Clone small Gaussians and split large ones whose mean gradient reaches the
// threshold, then prune transparent (and, with prune_big, oversized) ones.
// Statistics are reset afterwards, as in the reference.
DensifyResult DensifyAndPrune(const DensifyOptions& options, double scene_extent, bool prune_big, fitting::Rng* rng,
                              splat::GaussianSet* gaussians, AdamState* adam, DensifyStats* stats);

// Prune only (no growth): transparent and optionally oversized Gaussians.
size_t Prune(const DensifyOptions& options, double scene_extent, bool prune_big, splat::GaussianSet* gaussians,
             AdamState* adam, DensifyStats* stats);

// Clamps every opacity to at most `max_opacity` (the reference uses 0.01) and
// zeroes the opacity group's Adam moments (its step count is kept).
void ResetOpacities(double max_opacity, splat::GaussianSet* gaussians, AdamState* adam);

// Sizes Adam moments to the set's arrays (zeros), step counts 0.
void InitAdamState(const splat::GaussianSet& gaussians, AdamState* adam);

// Raises the SH degree by one (new coefficients and their moments zero).
void RaiseShDegree(splat::GaussianSet* gaussians, AdamState* adam);

}  // namespace carf::gs_train
