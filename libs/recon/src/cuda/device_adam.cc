#include "carf/recon/device_adam.h"

#include <cmath>

#include "cuda/device_kernels.h"

namespace carf::recon {

void DeviceAdamStep(const AdamOptions& o, double lr_dc, double lr_rest, int period, const float* grads,
                    size_t count, float* params, float* m, float* v, AdamMoments* moments) {
  moments->step += 1;
  const double b1 = o.beta1, b2 = o.beta2;
  const double c1 = 1.0 - std::pow(b1, static_cast<double>(moments->step));
  const double c2 = 1.0 - std::pow(b2, static_cast<double>(moments->step));
  const cuda::AdamScalarsF k{static_cast<float>(b1), static_cast<float>(1.0 - b1), static_cast<float>(b2),
                             static_cast<float>(1.0 - b2), static_cast<float>(1.0 / std::sqrt(c2)),
                             static_cast<float>(o.epsilon)};
  cuda::DeviceAdam(count, k, static_cast<float>(lr_dc / c1), static_cast<float>(lr_rest / c1), period, grads, params,
                   m, v);
}

}  // namespace carf::recon
