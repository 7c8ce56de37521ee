// Front-to-back alpha compositing constants and the per-(pixel, Gaussian)
// weight, with the conventions of the Inria reference rasterizer
// (docs/rasterizer.md):
//   power = -1/2 (A dx^2 + C dy^2) - B dx dy,   d = pixel - mean2d
//   skip when power > 0 (numerical guard of the reference)
//   alpha = min(0.99, opacity * exp(power)); skip when alpha < 1/255
//   stop the pixel (without compositing this Gaussian) when T (1 - alpha) < 1e-4
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "carf/splat/math/host_device.h"

namespace carf::splat {

inline constexpr int kTileSize = 16;  // 16x16 pixel tiles
inline constexpr double kMaxAlpha = 0.99;
inline constexpr double kMinAlpha = 1.0 / 255.0;
inline constexpr double kMinTransmittance = 1e-4;

// exp(x) for the Gaussian falloff. float: a branch-free Cephes-style
// polynomial (within 1 ulp of the rounded exact value on [-87, 0], measured over
// every float there) that vectorises without -ffast-math;
// double: std::exp (used by the finite-difference tests). Inputs above 0 are
// clamped to 0 (those pixels are skipped anyway), inputs below -87 to -87.
template <typename T>
CARF_HOST_DEVICE inline T GaussianExp(T x) {
  return std::exp(x);
}

// The float exp's polynomial on a float, or (the CPU tile kernels) on a
// vector of floats: returns y and n with exp(x) = y 2^n, x clamped to
// [-87, 0] first.
template <typename V>
CARF_HOST_DEVICE inline V ExpPolynomial(V x, V* n_out) {
  const V zero = V{} + 0.0f, lo = V{} - 87.0f;
  x = x > zero ? zero : x;
  x = x < lo ? lo : x;
  // n = round(x / ln 2) via the 1.5 * 2^23 trick (exact for |n| < 2^22).
  const V fx = x * 1.44269504088896341f;
  const V n = (fx + 12582912.0f) - 12582912.0f;
  V r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  // exp(r) = 1 + r + r^2 P(r), P of degree 5 evaluated in Estrin's scheme
  // (three independent pairs, then r^2 and r^4): a shorter dependency chain
  // than Horner's rule, which is what bounds the tile kernels.
  const V r2 = r * r;
  const V r4 = r2 * r2;
  const V p01 = r * 1.6666665459e-1f + 5.0000001201e-1f;
  const V p23 = r * 8.3334519073e-3f + 4.1665795894e-2f;
  const V p45 = r * 1.9875691500e-4f + 1.3981999507e-3f;
  const V p = (p01 + r2 * p23) + r4 * p45;
  V y = (r2 * p + r) + 1.0f;
  *n_out = n;
  return y;
}

template <>
CARF_HOST_DEVICE inline float GaussianExp<float>(float x) {
  float n;
  const float y = ExpPolynomial(x, &n);
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return y * scale;
}

// The exponent of the 2D Gaussian at offset (dx, dy) = pixel - mean for the
// conic (A, B, C) = inverse 2D covariance [[A, B], [B, C]].
template <typename T>
CARF_HOST_DEVICE inline T GaussianPower(const T conic[3], T dx, T dy) {
  return T(-0.5) * (conic[0] * dx * dx + conic[2] * dy * dy) - conic[1] * dx * dy;
}

}  // namespace carf::splat
