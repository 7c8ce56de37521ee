#include "carf/fitting/adam.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::fitting {

namespace {

struct AdamScalars {
  float b1, one_minus_b1, b2, one_minus_b2, inv_sqrt_c2, eps;
};

// One span of consecutive values: m and v updated, then
// p -= step (m / (sqrt(v) / sqrt(1 - beta2^t) + eps)), the reference's order.
void AdamSpan(const AdamScalars& k, const float* __restrict steps, const float* __restrict g, size_t n,
              float* __restrict p, float* __restrict m, float* __restrict v) {
  for (size_t i = 0; i < n; ++i) {
    const float mi = k.b1 * m[i] + k.one_minus_b1 * g[i];
    const float vi = k.b2 * v[i] + k.one_minus_b2 * (g[i] * g[i]);
    m[i] = mi;
    v[i] = vi;
    const float denom = std::sqrt(vi) * k.inv_sqrt_c2 + k.eps;
    p[i] -= steps[i] * (mi / denom);
  }
}

}  // namespace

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
  // Element-wise in float, as the reference's (PyTorch) Adam: the scalars are
  // formed in double once, then m, v, the denominator and the step are float
  // operations that vectorise. Chunks on the pool give the serial result bit
  // for bit. Chunks start on multiples of the rate period, so a chunk walks
  // the per-value step sizes without a division per element; the period is
  // widened to a multiple of itself of at least kMinSpan values (the sizes
  // repeated), so that each span is long enough to vectorise.
  constexpr size_t kMinSpan = 1024;
  const size_t rates = lrs_period > 0 ? lrs_period : 1;
  const size_t period = rates * ((kMinSpan + rates - 1) / rates);
  std::vector<float> step_sizes(period);  // lr / (1 - beta1^t) per value of the period
  for (size_t j = 0; j < period; ++j) step_sizes[j] = static_cast<float>((lrs_period > 0 ? lrs[j % rates] : lr) / correction1);
  const AdamScalars k{static_cast<float>(b1), static_cast<float>(1.0 - b1), static_cast<float>(b2),
                      static_cast<float>(1.0 - b2), static_cast<float>(1.0 / sqrt_c2),
                      static_cast<float>(options.epsilon)};
  const size_t blocks = (n + period - 1) / period;
  const float* steps = step_sizes.data();
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(blocks), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    const size_t end = std::min(n, static_cast<size_t>(e) * period);
    for (size_t base = static_cast<size_t>(b) * period; base < end; base += period) {
      const size_t count = std::min(end, base + period) - base;
      AdamSpan(k, steps, grads + base, count, params + base, m + base, v + base);
    }
  }, std::max<std::ptrdiff_t>(1, static_cast<std::ptrdiff_t>(16384 / period)));
}

}  // namespace carf::fitting
