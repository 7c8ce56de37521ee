// Initial Gaussians for RGB pretraining (the Inria reference's recipe):
// one Gaussian per sparse point, colour from the point (SH DC only, degree 0),
// isotropic scale sqrt(mean squared distance to the 3 nearest other points)
// found with a FLANN k-d tree (clamped below at sqrt(1e-7) as the reference),
// identity rotation, opacity 0.1. When the model has fewer than
// min_points points, a random cloud is used instead.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "carf/colmap/reconstruction.h"
#include "carf/fitting/random.h"
#include "carf/splat/gaussians.h"

namespace carf::gs_train {

struct InitOptions {
  size_t min_points = 100;        // fewer sparse points than this: random cloud
  size_t random_points = 10000;   // size of the random cloud
  double initial_opacity = 0.1;
};

// For each point, the mean squared distance to its k nearest other points
// (exact k-d tree search; fewer neighbours when there are fewer points; 0 for
// a single point).
std::vector<float> MeanSquaredKnnDistance(const std::vector<float>& xyz, int k = 3);

// Gaussians at `xyz` (N x 3) with colours `rgb` (N x 3 in [0, 1]).
splat::GaussianSet GaussiansFromPoints(const std::vector<float>& xyz, const std::vector<float>& rgb,
                                       const InitOptions& options);

// From the model's points, or a random cloud (uniform in a cube of half-side
// `extent` around `center`, random colours) when there are too few.
splat::GaussianSet InitialGaussians(const colmap::Reconstruction& model, const Eigen::Vector3d& center,
                                    double extent, const InitOptions& options, fitting::Rng* rng, bool* used_random);

}  // namespace carf::gs_train
