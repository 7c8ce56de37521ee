// Deterministic random numbers for scene generation.
//
// Everything the generator draws goes through these helpers so that one seed
// gives byte-identical scenes on every platform: std::mt19937_64's output
// sequence is fixed by the C++ standard, but the std:: distributions are
// implementation-defined, so the distributions here are written out.
//
// Two kinds of streams:
//   Rng            a sequential stream (std::mt19937_64) for scene layout;
//   HashUnit(...)  a counter-based value (SplitMix64 of a key), used where
//                  work runs in parallel (per-pixel shadow samples) so the
//                  result does not depend on thread scheduling.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace carf::synth {

// SplitMix64 finaliser: a bijective 64-bit mix.
uint64_t Mix64(uint64_t x);

// Combines keys into one 64-bit hash (order matters).
uint64_t HashKeys(uint64_t a, uint64_t b, uint64_t c = 0, uint64_t d = 0);

// FNV-1a of a string (std::hash is implementation-defined).
uint64_t HashString(const std::string& s);

// Uniform double in [0, 1) from the top 53 bits of a 64-bit value.
inline double UnitFromBits(uint64_t bits) {
  return static_cast<double>(bits >> 11) * (1.0 / 9007199254740992.0);
}

// Uniform [0, 1) as a pure function of the keys.
inline double HashUnit(uint64_t a, uint64_t b, uint64_t c = 0, uint64_t d = 0) {
  return UnitFromBits(HashKeys(a, b, c, d));
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  uint64_t Bits() { return engine_(); }
  // Uniform in [0, 1).
  double Uniform() { return UnitFromBits(engine_()); }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [lo, hi] (inclusive), unbiased (rejection sampling).
  int UniformInt(int lo, int hi);
  // Standard normal (Box-Muller on two uniforms; the second value is dropped
  // so the stream position does not depend on earlier calls' parity).
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  bool Bernoulli(double p) { return Uniform() < p; }
  // Index drawn proportionally to non-negative weights (at least one > 0).
  int Categorical(const std::vector<double>& weights);
  // Fisher-Yates shuffle of indices 0..n-1.
  std::vector<int> Permutation(int n);

 private:
  std::mt19937_64 engine_;
};

}  // namespace carf::synth
