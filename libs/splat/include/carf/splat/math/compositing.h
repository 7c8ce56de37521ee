// Front-to-back alpha compositing constants and the per-(pixel, Gaussian)
// weight, with the conventions of the Inria reference rasterizer
// (docs/rasterizer.md):
//   power = -1/2 (A dx^2 + C dy^2) - B dx dy,   d = pixel - mean2d
//   skip when power > 0 (numerical guard of the reference)
//   alpha = min(0.99, opacity * exp(power)); skip when alpha < 1/255
//   stop the pixel (without compositing this Gaussian) when T (1 - alpha) < 1e-4
#pragma once

#include <cmath>

#include "carf/splat/math/host_device.h"

namespace carf::splat {

inline constexpr int kTileSize = 16;  // 16x16 pixel tiles
inline constexpr double kMaxAlpha = 0.99;
inline constexpr double kMinAlpha = 1.0 / 255.0;
inline constexpr double kMinTransmittance = 1e-4;

// exp(x) for the Gaussian falloff. double: std::exp (used by the
// finite-difference tests). float: a branch-free polynomial that vectorises
// without -ffast-math (GaussianExpFloat below), evaluated by the scalar code
// and, lane for lane with the same operations, by the CPU tile kernels.
template <typename T>
CARF_HOST_DEVICE inline T GaussianExp(T x) {
  return std::exp(x);
}

// The float exp on a float or (the CPU tile kernels) on a vector of floats.
// Only x in [-6, 0] matters: exp(-6) < 1/255, so a pixel whose power is below
// -6 skips the Gaussian whatever its opacity (alpha < 1/255), and power > 0 is
// skipped by the reference's guard. x is clamped to that range, then
// exp(x) = exp(x / 8)^8: a degree-6 polynomial on [-0.75, 0] (coefficients
// fitted for minimax relative error, constant term exactly 1) and three
// squarings. No range reduction by ln 2 and no exponent-bit arithmetic: the
// chain from power to alpha is what bounds the tile kernels (docs/splat.md).
// Measured over every float in [-6, 0] against exp in double: mean relative
// error 3.4e-8, worst 2.0e-6 (about 31 ulp, from the squarings amplifying the
// polynomial's rounding); exact 1 at 0; 0.00247875 (< 1/255) below -6. The
// math test pins these bounds.
inline constexpr float kGaussianExpLowest = -6.0f;

// exp(8 u) for u in [-0.75, 0] (u = x / 8, already clamped): the polynomial
// and the squarings of GaussianExpFloat. The CPU tile kernels form u directly
// (their exponent coefficients carry the 1/8) and clamp it with min / max.
template <typename V>
CARF_HOST_DEVICE CARF_FORCE_INLINE V GaussianExpScaledFloat(V u) {
  const V u2 = u * u;
  const V u4 = u2 * u2;
  // Estrin's scheme: three independent pairs, then u^2 and u^4.
  const V p01 = u * 9.9999973284e-01f + 1.0f;
  const V p23 = u * 1.6661250901e-01f + 4.9999347342e-01f;
  const V p45 = u * 7.9112700691e-03f + 4.1456332832e-02f;
  V y = (p01 + u2 * p23) + u4 * (p45 + u2 * 9.5526219353e-04f);
  y = y * y;
  y = y * y;
  return y * y;
}

template <typename V>
CARF_HOST_DEVICE CARF_FORCE_INLINE V GaussianExpFloat(V x) {
  const V zero = V{} + 0.0f, lo = V{} + kGaussianExpLowest;
  x = x > zero ? zero : x;
  x = x < lo ? lo : x;
  return GaussianExpScaledFloat(x * 0.125f);  // exact: a power of two
}

template <>
CARF_HOST_DEVICE inline float GaussianExp<float>(float x) {
  return GaussianExpFloat(x);
}

// The exponent of the 2D Gaussian at offset (dx, dy) = pixel - mean for the
// conic (A, B, C) = inverse 2D covariance [[A, B], [B, C]].
template <typename T>
CARF_HOST_DEVICE inline T GaussianPower(const T conic[3], T dx, T dy) {
  return T(-0.5) * (conic[0] * dx * dx + conic[2] * dy * dy) - conic[1] * dx * dy;
}

}  // namespace carf::splat
