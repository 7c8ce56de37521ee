#include "carf/recon/adam.h"

#include <cmath>

#include "carf/core/error.h"

namespace carf::recon {

const char* ParamGroupName(ParamGroup group) {
  switch (group) {
    case ParamGroup::kMeans: return "means";
    case ParamGroup::kLogScales: return "log_scales";
    case ParamGroup::kRotations: return "rotations";
    case ParamGroup::kLogitOpacities: return "logit_opacities";
    case ParamGroup::kSh: return "sh";
    case ParamGroup::kCount: break;
  }
  return "?";
}

void AdamUpdate(const AdamOptions& options, double lr, const float* grads, size_t n, float* params,
                AdamMoments* moments, const double* lrs, size_t lrs_period) {
  CARF_ASSERT(moments->m.size() == n && moments->v.size() == n);
  moments->step += 1;
  const double b1 = options.beta1, b2 = options.beta2;
  const double correction1 = 1.0 - std::pow(b1, static_cast<double>(moments->step));
  const double correction2 = 1.0 - std::pow(b2, static_cast<double>(moments->step));
  const double sqrt_c2 = std::sqrt(correction2);
  float* m = moments->m.data();
  float* v = moments->v.data();
  // One pass, element-wise; n is at most a few million so this stays serial
  // and bit-reproducible.
  for (size_t i = 0; i < n; ++i) {
    const float g = grads[i];
    m[i] = static_cast<float>(b1 * m[i] + (1.0 - b1) * g);
    v[i] = static_cast<float>(b2 * v[i] + (1.0 - b2) * static_cast<double>(g) * g);
    const double rate = (lrs_period > 0) ? lrs[i % lrs_period] : lr;
    const double denom = std::sqrt(static_cast<double>(v[i])) / sqrt_c2 + options.epsilon;
    params[i] = static_cast<float>(params[i] - rate / correction1 * m[i] / denom);
  }
}

}  // namespace carf::recon
