// device_adam.h: adam.h's update on device arrays, in float and in the same
// order of operations as the CPU's AdamSpan.
//
// Work mapping: one thread per value, blocks of 256; each thread reads and
// writes only its own entries. The bias corrections are formed on the host
// in double, as on the CPU.
#include "carf/fitting/device_adam.h"

#include <cmath>

#include "carf/core/cuda_memory.h"

namespace carf::fitting {
namespace {

using carf::cuda::BlocksFor;

struct AdamScalarsF {
  float b1, one_minus_b1, b2, one_minus_b2, inv_sqrt_c2, eps;
};

// step_dc for every value, or, when period > 0, step_dc for value i with
// i % period < 3 and step_rest for the others; step_* = lr / (1 - beta1^t).
__global__ void AdamKernel(size_t n, AdamScalarsF k, float step_dc, float step_rest, int period,
                           const float* __restrict__ g, float* __restrict__ p, float* __restrict__ m,
                           float* __restrict__ v) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  const float step = period > 0 && static_cast<int>(i % period) >= 3 ? step_rest : step_dc;
  const float gi = g[i];
  // __fmul_rn / __fadd_rn: no contraction into fused multiply-adds, the
  // CPU's operations one by one.
  const float mi = __fadd_rn(__fmul_rn(k.b1, m[i]), __fmul_rn(k.one_minus_b1, gi));
  const float vi = __fadd_rn(__fmul_rn(k.b2, v[i]), __fmul_rn(k.one_minus_b2, __fmul_rn(gi, gi)));
  m[i] = mi;
  v[i] = vi;
  const float denom = __fadd_rn(__fmul_rn(sqrtf(vi), k.inv_sqrt_c2), k.eps);
  p[i] = __fsub_rn(p[i], __fmul_rn(step, __fdiv_rn(mi, denom)));
}

}  // namespace

void DeviceAdamStep(const AdamOptions& o, double lr_dc, double lr_rest, int period, const float* grads,
                    size_t count, float* params, float* m, float* v, AdamMoments* moments) {
  moments->step += 1;
  if (count == 0) return;
  const double b1 = o.beta1, b2 = o.beta2;
  const double c1 = 1.0 - std::pow(b1, static_cast<double>(moments->step));
  const double c2 = 1.0 - std::pow(b2, static_cast<double>(moments->step));
  const AdamScalarsF k{static_cast<float>(b1), static_cast<float>(1.0 - b1), static_cast<float>(b2),
                       static_cast<float>(1.0 - b2), static_cast<float>(1.0 / std::sqrt(c2)),
                       static_cast<float>(o.epsilon)};
  CARF_LAUNCH(AdamKernel, BlocksFor(count), 256)(count, k, static_cast<float>(lr_dc / c1),
                                                 static_cast<float>(lr_rest / c1), period, grads, params, m, v);
  CARF_CUDA_CHECK_LAUNCH("AdamKernel");
}

}  // namespace carf::fitting
