// A set of 3D Gaussians: parameters only, as a structure of arrays. No
// optimiser state, no I/O (ply_io.h), no rendering (rasterizer.h).
//
// Parameter spaces (the names say which):
//   means            N x 3  world coordinates
//   log_scales       N x 3  natural log of the per-axis standard deviations
//   rotations        N x 4  quaternion (w, x, y, z); unit when loaded, the
//                           rasterizer normalises whatever it is given
//   logit_opacities  N      opacity = sigmoid(logit)
//   sh               N x K x 3  SH coefficients, K = (sh_degree + 1)^2,
//                           coefficient-major with the RGB channel inner
//                           (sh[(n*K + k)*3 + c]); k = 0 is the DC term
//   extra            N x E  optional per-Gaussian channels (features, logits)
#pragma once

#include <cstddef>
#include <vector>

namespace carf::splat {

struct GaussianSet {
  int sh_degree = 0;  // 0..3
  int num_extra = 0;  // E
  std::vector<float> means;
  std::vector<float> log_scales;
  std::vector<float> rotations;
  std::vector<float> logit_opacities;
  std::vector<float> sh;
  std::vector<float> extra;

  size_t size() const { return logit_opacities.size(); }
  int num_sh_coeffs() const { return (sh_degree + 1) * (sh_degree + 1); }

  // Resizes every array for n Gaussians (new entries: zero, identity rotation).
  void Resize(size_t n);
  // Throws InputError when array sizes disagree or the degree is out of range.
  void Check() const;
};

}  // namespace carf::splat
