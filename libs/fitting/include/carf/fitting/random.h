// Portable random numbers for training: std::mt19937_64 (its state is what
// the checkpoint stores) with our own uniform/normal transforms, so results do
// not depend on a standard library's distribution implementation or hidden
// distribution state.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace carf::fitting {

using Rng = std::mt19937_64;

// Uniform in [0, 1) with 53 random bits.
inline double Uniform01(Rng& rng) { return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0); }

// Standard normal (Box-Muller, one value per call).
inline double StandardNormal(Rng& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// Uniform integer in [0, n) (n > 0), by rejection.
inline uint64_t UniformIndex(Rng& rng, uint64_t n) {
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t x;
  do {
    x = rng();
  } while (x >= limit);
  return x % n;
}

}  // namespace carf::fitting
