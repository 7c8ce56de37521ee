#include "carf/recon/adam.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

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
  // Element-wise, so chunks on the pool give the serial result bit for bit.
  // Chunks start on multiples of the rate period, so a chunk walks the
  // per-value rates without a division per element.
  const size_t period = lrs_period > 0 ? lrs_period : 1;
  const size_t blocks = (n + period - 1) / period;
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(blocks), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    const size_t end = std::min(n, static_cast<size_t>(e) * period);
    for (size_t base = static_cast<size_t>(b) * period; base < end; base += period) {
      const size_t stop = std::min(end, base + period);
      for (size_t i = base; i < stop; ++i) {
        const float g = grads[i];
        m[i] = static_cast<float>(b1 * m[i] + (1.0 - b1) * g);
        v[i] = static_cast<float>(b2 * v[i] + (1.0 - b2) * static_cast<double>(g) * g);
        const double rate = (lrs_period > 0) ? lrs[i - base] : lr;
        const double denom = std::sqrt(static_cast<double>(v[i])) / sqrt_c2 + options.epsilon;
        params[i] = static_cast<float>(params[i] - rate / correction1 * m[i] / denom);
      }
    }
  }, std::max<std::ptrdiff_t>(1, static_cast<std::ptrdiff_t>(16384 / period)));
}

}  // namespace carf::recon
