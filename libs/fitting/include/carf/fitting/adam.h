// Adam over flat float arrays, shared by the fitting stages (3DGS
// pretraining, libs/gs_train; the referring field, libs/refer). Each caller
// keeps one AdamMoments per parameter group.
//
// Update, as torch.optim.Adam with the Inria 3DGS epsilon:
//   step += 1
//   m = beta1 m + (1 - beta1) g
//   v = beta2 v + (1 - beta2) g^2
//   p -= lr * (m / (1 - beta1^step)) / (sqrt(v / (1 - beta2^step)) + epsilon)
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace carf::fitting {

struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-15;  // the Inria reference's value
};

// Moments of one parameter array (same length and layout as the array).
struct AdamMoments {
  std::vector<float> m;
  std::vector<float> v;
  int64_t step = 0;  // shared by the whole group, as torch keeps it per tensor
};

// One Adam step over n values with a learning rate per value: lr[i] =
// lrs[i % lrs_period] when lrs_period > 0 (used for the SH group, whose DC and
// higher coefficients have different rates), else `lr` for all.
void AdamUpdate(const AdamOptions& options, double lr, const float* grads, size_t n, float* params,
                AdamMoments* moments, const double* lrs = nullptr, size_t lrs_period = 0);

}  // namespace carf::fitting
