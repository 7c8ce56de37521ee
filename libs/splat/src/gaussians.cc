#include "carf/splat/gaussians.h"

#include "carf/core/error.h"

namespace carf::splat {

void GaussianSet::Resize(size_t n) {
  const size_t old = size();
  means.resize(n * 3, 0.0f);
  log_scales.resize(n * 3, 0.0f);
  rotations.resize(n * 4, 0.0f);
  for (size_t i = old; i < n; ++i) rotations[i * 4] = 1.0f;
  logit_opacities.resize(n, 0.0f);
  sh.resize(n * static_cast<size_t>(num_sh_coeffs()) * 3, 0.0f);
  extra.resize(n * static_cast<size_t>(num_extra), 0.0f);
}

void GaussianSet::Check() const {
  if (sh_degree < 0 || sh_degree > 3) ThrowInput("Gaussian set: SH degree {} is not in 0..3", sh_degree);
  if (num_extra < 0) ThrowInput("Gaussian set: negative number of extra channels");
  const size_t n = size();
  auto expect = [&](const std::vector<float>& v, size_t per, const char* name) {
    if (v.size() != n * per)
      ThrowInput("Gaussian set: {} has {} values, expected {} x {}", name, v.size(), n, per);
  };
  expect(means, 3, "means");
  expect(log_scales, 3, "log_scales");
  expect(rotations, 4, "rotations");
  expect(sh, static_cast<size_t>(num_sh_coeffs()) * 3, "sh");
  expect(extra, static_cast<size_t>(num_extra), "extra");
}

}  // namespace carf::splat
