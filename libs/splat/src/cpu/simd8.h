// Eight-lane vectors for the tile kernels (internal), as GCC/Clang vector
// extensions: one segment of a tile (8 pixels) is one value. The compiler
// lowers them to the ISA of the translation unit (one 256-bit register per
// float vector with AVX2, two 128-bit ones with SSE2), so the same kernel
// source serves every build; comparisons give lane masks (-1 / 0) and
// selects are explicit, which keeps the loops free of branches without
// relying on the auto-vectoriser's if-conversion.
//
// The arithmetic is the scalar code's, operation for operation (no implicit
// contraction: the tile units are built with -ffp-contract=off), except the
// explicit fused multiply-adds (Fma8): one instruction in the AVX2 + FMA
// unit, a product and a sum in the baseline unit. So the baseline build's
// results equal the scalar formulas in compositing.h, the AVX2 build's agree
// with them to float rounding; each is deterministic.
//
// Included by tile_common.h (the tile kernels) only: everything lives in the ISA namespace
// CARF_TILE_NAMESPACE, so that the AVX2 and baseline units never share an
// (inline) definition compiled for the other ISA.

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <utility>

#include "carf/splat/math/compositing.h"

// The AVX-only specialisations below are compiled where the unit is built
// for AVX (__AVX__) or, with GCC, where tiles_avx2.cc selects AVX2 by a target
// pragma (CARF_TILE_AVX2; GCC 12 does not define __AVX__ there).
#if defined(__AVX__) || defined(CARF_TILE_AVX2)
#define CARF_SIMD8_AVX 1
#endif

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

template <typename T>
struct Simd8;

template <>
struct Simd8<float> {
  typedef float V __attribute__((vector_size(32)));
  typedef int32_t M __attribute__((vector_size(32)));
  using Int = int32_t;
};

template <>
struct Simd8<double> {
  typedef double V __attribute__((vector_size(64)));
  typedef int64_t M __attribute__((vector_size(64)));
  using Int = int64_t;
};

// Loads and stores of 8 consecutive values (the scratch arrays are aligned).
template <typename V, typename E>
inline V Load8(const E* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}

template <typename V, typename E>
inline void Store8(E* p, const V& v) {
  std::memcpy(p, &v, sizeof(V));
}

// All lanes x (a broadcast; V{} + x would be an addition, which turns -0
// into +0 and is not folded away).
template <typename V, typename E>
inline V Splat8(E x) {
  using L = std::remove_reference_t<decltype(std::declval<V>()[0])>;
  const L v = static_cast<L>(x);
  return V{v, v, v, v, v, v, v, v};
}

// Lane select: m ? a : b per lane (m is a -1 / 0 mask).
template <typename M, typename V>
inline V Select8(const M& m, const V& a, const V& b) {
  return m ? a : b;
}

#if defined(CARF_SIMD8_AVX)
// One blend on the masks' sign bits where the unit is built for AVX (the
// generic select tests m != 0 first: two more operations on the chain).
template <>
inline Simd8<float>::V Select8(const Simd8<float>::M& m, const Simd8<float>::V& a, const Simd8<float>::V& b) {
  return __builtin_ia32_blendvps256(b, a, reinterpret_cast<Simd8<float>::V>(m));
}
template <>
inline Simd8<float>::M Select8(const Simd8<float>::M& m, const Simd8<float>::M& a, const Simd8<float>::M& b) {
  using F = Simd8<float>::V;
  return reinterpret_cast<Simd8<float>::M>(
      __builtin_ia32_blendvps256(reinterpret_cast<F>(b), reinterpret_cast<F>(a), reinterpret_cast<F>(m)));
}
#endif

// a * b + c per lane: one fused multiply-add (a single rounding) where the
// unit is built for AVX2 + FMA, else a product and a sum. The two builds
// therefore differ in the last bits wherever Fma8 is used (each is
// deterministic); the kernels use it only on values that every pass of one
// build computes through the same function (see tile_kernels.h).
template <typename V>
inline V Fma8(const V& a, const V& b, const V& c) {
  return a * b + c;
}
#if defined(CARF_SIMD8_AVX)
template <>
inline Simd8<float>::V Fma8(const Simd8<float>::V& a, const Simd8<float>::V& b, const Simd8<float>::V& c) {
  return __builtin_ia32_vfmaddps256(a, b, c);
}
#endif

// c - a * b per lane: one fused operation in the AVX2 + FMA unit (as Fma8).
template <typename V>
inline V Fnma8(const V& a, const V& b, const V& c) {
  return c - a * b;
}
#if defined(CARF_SIMD8_AVX)
template <>
inline Simd8<float>::V Fnma8(const Simd8<float>::V& a, const Simd8<float>::V& b, const Simd8<float>::V& c) {
  // fma(-a, b, c) is vfnmadd exactly (negation is exact); clang has no vfnmadd builtin.
  return __builtin_ia32_vfmaddps256(-a, b, c);
}
#endif

// True when some lane of the mask is set.
template <typename M>
inline bool Any8(const M& m) {
  auto acc = m[0];
  for (int l = 1; l < 8; ++l) acc |= m[l];
  return acc != 0;
}

#if defined(CARF_SIMD8_AVX)
// One instruction where the unit is built for AVX (the AVX2 kernels).
template <>
inline bool Any8(const Simd8<float>::M& m) {
  typedef float F8 __attribute__((vector_size(32)));
  return __builtin_ia32_movmskps256(reinterpret_cast<F8>(m)) != 0;
}
#endif

// Sum of the 8 lanes in a fixed order (deterministic).
template <typename V>
inline auto LaneSum8(const V& v) {
  auto s = v[0] * 0;
  for (int l = 0; l < 8; ++l) s += v[l];
  return s;
}

// Per-lane minimum and maximum (a < b ? a : b, a > b ? a : b): one
// instruction each in the AVX2 unit (the compiler turns the generic selects
// against constants into a compare and a mask operation).
template <typename V>
inline V Min8(const V& a, const V& b) {
  return a < b ? a : b;
}
template <typename V>
inline V Max8(const V& a, const V& b) {
  return a > b ? a : b;
}
#if defined(CARF_SIMD8_AVX)
template <>
inline Simd8<float>::V Min8(const Simd8<float>::V& a, const Simd8<float>::V& b) {
  return __builtin_ia32_minps256(a, b);
}
template <>
inline Simd8<float>::V Max8(const Simd8<float>::V& a, const Simd8<float>::V& b) {
  return __builtin_ia32_maxps256(a, b);
}
#endif

// The tile kernels' exponent argument is u = kArgScale (power + ln opacity),
// so that opacity exp(power) = exp(u / kArgScale): 1/8 for float, where
// GaussianExpScaledFloat (compositing.h) takes x / 8, so the scale rides in
// the per-Gaussian coefficients instead of one multiplication per lane; 1
// for double (std::exp, the finite-difference tests). Powers of two: exact.
template <typename T>
inline constexpr T kArgScale = T(1);
template <>
inline constexpr float kArgScale<float> = 0.125f;

// opacity exp(power) from u on 8 lanes. Float: u clamped to [-6/8, 0] (the
// range of GaussianExpFloat: below it alpha < 1/255, which the kernels' masks
// skip; above it power > 0, skipped by the reference's guard).
// GaussianExpScaledFloat's polynomial (compositing.h), its products and sums
// as fused multiply-adds (Fma8).
inline Simd8<float>::V AlphaFromArg8(Simd8<float>::V u) {
  using V = Simd8<float>::V;
  u = Max8(Min8(u, V{}), Splat8<V>(kArgScale<float> * kGaussianExpLowest));
  const V u2 = u * u;
  const V u4 = u2 * u2;
  const V p01 = Fma8(u, Splat8<V>(9.9999973284e-01f), Splat8<V>(1.0f));
  const V p23 = Fma8(u, Splat8<V>(1.6661250901e-01f), Splat8<V>(4.9999347342e-01f));
  const V p45 = Fma8(u, Splat8<V>(7.9112700691e-03f), Splat8<V>(4.1456332832e-02f));
  V y = Fma8(u4, Fma8(u2, Splat8<V>(9.5526219353e-04f), p45), Fma8(u2, p23, p01));
  y = y * y;
  y = y * y;
  return y * y;
}

inline Simd8<double>::V AlphaFromArg8(Simd8<double>::V u) {
  for (int l = 0; l < 8; ++l) u[l] = std::exp(u[l]);
  return u;
}

// exp(x) on 8 lanes, x clamped to [-87, 88] (the factored alpha of the tile
// kernels, x in [-30, 16] there): x = n ln 2 + f with n rounded to nearest
// (the 1.5 * 2^23 shift) and ln 2 split in two (Cody and Waite; n ln2_hi is
// exact for |n| < 2^15), exp(f) for |f| <= ln(2) / 2 by its degree-7 Taylor
// polynomial (truncation below 5e-9), times 2^n built in the exponent bits.
// Relative error a few 1e-8 (float rounding). Double: std::exp per lane.
inline Simd8<float>::V ExpWide8(Simd8<float>::V x) {
  using V = Simd8<float>::V;
  using I = Simd8<float>::M;
  const V shift = Splat8<V>(12582912.0f);
  x = Max8(Min8(x, Splat8<V>(88.0f)), Splat8<V>(-87.0f));
  const V n = Fma8(x, Splat8<V>(1.44269504089f), shift) - shift;
  const V f = Fma8(n, Splat8<V>(2.12194440e-4f), Fma8(n, Splat8<V>(-0.693359375f), x));
  const V f2 = f * f;
  const V f4 = f2 * f2;
  const V p01 = f + 1.0f;
  const V p23 = Fma8(f, Splat8<V>(1.66666667e-1f), Splat8<V>(0.5f));
  const V p45 = Fma8(f, Splat8<V>(8.33333333e-3f), Splat8<V>(4.16666667e-2f));
  const V p67 = Fma8(f, Splat8<V>(1.98412698e-4f), Splat8<V>(1.38888889e-3f));
  const V y = Fma8(f4, Fma8(f2, p67, p45), Fma8(f2, p23, p01));
  const I bits = (__builtin_convertvector(n, I) + 127) << 23;
  return y * (V)bits;  // vector cast: the same bits as floats
}

inline Simd8<double>::V ExpWide8(Simd8<double>::V x) {
  for (int l = 0; l < 8; ++l) x[l] = std::exp(x[l]);
  return x;
}

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
