// Real spherical harmonics up to degree 3 with the constants and basis order
// of the Inria reference (computeColorFromSH): colour = sum_k b_k(dir) sh_k
// + 0.5, clamped at 0 per channel; dir = normalise(mean - camera centre).
// Coefficient layout for one Gaussian: sh[k * 3 + c], k < (degree+1)^2,
// c = channel (coefficient-major, channel inner).
#pragma once

#include <cmath>
#include <type_traits>

#include "carf/splat/math/host_device.h"

namespace carf::splat {

inline constexpr int kMaxShDegree = 3;
CARF_HOST_DEVICE constexpr int NumShCoeffs(int degree) { return (degree + 1) * (degree + 1); }

// fn(std::integral_constant<int, degree>{}) for degree 0..3; degrees outside
// that range are clamped to it (the callers check the range first).
template <typename F>
CARF_HOST_DEVICE inline void ShDispatch(int degree, F&& fn) {
  if (degree <= 0) {
    fn(std::integral_constant<int, 0>{});
  } else if (degree == 1) {
    fn(std::integral_constant<int, 1>{});
  } else if (degree == 2) {
    fn(std::integral_constant<int, 2>{});
  } else {
    fn(std::integral_constant<int, 3>{});
  }
}

namespace sh_constants {
inline constexpr double kC0 = 0.28209479177387814;
inline constexpr double kC1 = 0.4886025119029199;
inline constexpr double kC2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005,
                                  -1.0925484305920792, 0.5462742152960396};
inline constexpr double kC3[7] = {-0.5900435899266435, 2.890611442640554, -0.4570457994644658,
                                  0.3731763325901154,  -0.4570457994644658, 1.445305721320277,
                                  -0.5900435899266435};
}  // namespace sh_constants

// The basis b_k(dir) for k < NumShCoeffs(D) and, with kDeriv, its
// derivative d b_k / d dir (d_basis[k * 3 + axis]). The degree is a template
// argument so that the callers' loops over the coefficients unroll and the
// basis stays in registers; the runtime-degree functions below dispatch.
template <int D, bool kDeriv, typename T>
CARF_HOST_DEVICE inline void ShBasisT(const T dir[3], T basis[16], T* d_basis) {
  using namespace sh_constants;
  const T x = dir[0], y = dir[1], z = dir[2];
  basis[0] = T(kC0);
  if constexpr (kDeriv) d_basis[0] = d_basis[1] = d_basis[2] = T(0);
  if constexpr (D < 1) return;
  const T c1 = T(kC1);
  basis[1] = -c1 * y;
  basis[2] = c1 * z;
  basis[3] = -c1 * x;
  if constexpr (kDeriv) {
    const T d[9] = {T(0), -c1, T(0), T(0), T(0), c1, -c1, T(0), T(0)};
    for (int i = 0; i < 9; ++i) d_basis[3 + i] = d[i];
  }
  if constexpr (D < 2) return;
  const T xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  const T c20 = T(kC2[0]), c21 = T(kC2[1]), c22 = T(kC2[2]), c23 = T(kC2[3]), c24 = T(kC2[4]);
  basis[4] = c20 * xy;
  basis[5] = c21 * yz;
  basis[6] = c22 * (T(2) * zz - xx - yy);
  basis[7] = c23 * xz;
  basis[8] = c24 * (xx - yy);
  if constexpr (kDeriv) {
    const T d[15] = {c20 * y, c20 * x, T(0),
                     T(0), c21 * z, c21 * y,
                     T(-2) * c22 * x, T(-2) * c22 * y, T(4) * c22 * z,
                     c23 * z, T(0), c23 * x,
                     T(2) * c24 * x, T(-2) * c24 * y, T(0)};
    for (int i = 0; i < 15; ++i) d_basis[12 + i] = d[i];
  }
  if constexpr (D < 3) return;
  const T c30 = T(kC3[0]), c31 = T(kC3[1]), c32 = T(kC3[2]), c33 = T(kC3[3]), c34 = T(kC3[4]),
          c35 = T(kC3[5]), c36 = T(kC3[6]);
  basis[9] = c30 * y * (T(3) * xx - yy);
  basis[10] = c31 * xy * z;
  basis[11] = c32 * y * (T(4) * zz - xx - yy);
  basis[12] = c33 * z * (T(2) * zz - T(3) * xx - T(3) * yy);
  basis[13] = c34 * x * (T(4) * zz - xx - yy);
  basis[14] = c35 * z * (xx - yy);
  basis[15] = c36 * x * (xx - T(3) * yy);
  if constexpr (kDeriv) {
    const T d[21] = {T(6) * c30 * xy, c30 * (T(3) * xx - T(3) * yy), T(0),
                     c31 * yz, c31 * xz, c31 * xy,
                     T(-2) * c32 * xy, c32 * (T(4) * zz - xx - T(3) * yy), T(8) * c32 * yz,
                     T(-6) * c33 * xz, T(-6) * c33 * yz, c33 * (T(6) * zz - T(3) * xx - T(3) * yy),
                     c34 * (T(4) * zz - T(3) * xx - yy), T(-2) * c34 * xy, T(8) * c34 * xz,
                     T(2) * c35 * xz, T(-2) * c35 * yz, c35 * (xx - yy),
                     c36 * (T(3) * xx - T(3) * yy), T(-6) * c36 * xy, T(0)};
    for (int i = 0; i < 21; ++i) d_basis[27 + i] = d[i];
  }
}

template <typename T>
CARF_HOST_DEVICE inline void ShBasis(int degree, const T dir[3], T basis[16], T* d_basis) {
  auto run = [&](auto d) {
    if (d_basis) {
      ShBasisT<decltype(d)::value, true>(dir, basis, d_basis);
    } else {
      ShBasisT<decltype(d)::value, false>(dir, basis, d_basis);
    }
  };
  ShDispatch(degree, run);
}

// View direction (unit) from the camera centre to the mean; returns |mean - centre|.
template <typename T>
CARF_HOST_DEVICE inline T ViewDirection(const T mean[3], const T center[3], T dir[3]) {
  T v[3] = {mean[0] - center[0], mean[1] - center[1], mean[2] - center[2]};
  T n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(n > T(1e-20))) n = T(1e-20);
  for (int i = 0; i < 3; ++i) dir[i] = v[i] / n;
  return n;
}

// RGB from SH: rgb[c] = max(0, sum_k b_k sh[k*3+c] + 0.5); clamped[c] marks
// the channels cut at 0 (their gradient is zero).
template <int D, typename T>
CARF_HOST_DEVICE inline void ShToRgbT(const T dir[3], const T* sh, T rgb[3], bool clamped[3]) {
  T basis[16];
  ShBasisT<D, false>(dir, basis, static_cast<T*>(nullptr));
  constexpr int n = NumShCoeffs(D);
  for (int c = 0; c < 3; ++c) {
    T acc = basis[0] * sh[c];
    for (int k = 1; k < n; ++k) acc += basis[k] * sh[k * 3 + c];
    acc += T(0.5);
    clamped[c] = acc < T(0);
    rgb[c] = clamped[c] ? T(0) : acc;
  }
}

template <typename T>
CARF_HOST_DEVICE inline void ShToRgb(int degree, const T dir[3], const T* sh, T rgb[3], bool clamped[3]) {
  ShDispatch(degree, [&](auto d) { ShToRgbT<decltype(d)::value>(dir, sh, rgb, clamped); });
}

// Backward of ShToRgb: writes dL/dsh (n x 3) and adds dL/dmean through the
// view direction.
template <int D, typename T>
CARF_HOST_DEVICE inline void ShToRgbBackwardT(const T dir[3], T dist, const T* sh, const bool clamped[3],
                                              const T drgb_in[3], T* dsh, T dmean[3]) {
  T basis[16], d_basis[48];
  ShBasisT<D, true>(dir, basis, d_basis);
  constexpr int n = NumShCoeffs(D);
  T drgb[3];
  for (int c = 0; c < 3; ++c) drgb[c] = clamped[c] ? T(0) : drgb_in[c];
  for (int k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c) dsh[k * 3 + c] = basis[k] * drgb[c];
  if constexpr (D < 1) return;
  T ddir[3] = {T(0), T(0), T(0)};
  for (int k = 1; k < n; ++k) {
    const T g = sh[k * 3 + 0] * drgb[0] + sh[k * 3 + 1] * drgb[1] + sh[k * 3 + 2] * drgb[2];
    for (int a = 0; a < 3; ++a) ddir[a] += g * d_basis[k * 3 + a];
  }
  const T dot = ddir[0] * dir[0] + ddir[1] * dir[1] + ddir[2] * dir[2];
  for (int a = 0; a < 3; ++a) dmean[a] += (ddir[a] - dir[a] * dot) / dist;
}

template <typename T>
CARF_HOST_DEVICE inline void ShToRgbBackward(int degree, const T dir[3], T dist, const T* sh, const bool clamped[3],
                                             const T drgb_in[3], T* dsh, T dmean[3]) {
  ShDispatch(degree,
             [&](auto d) { ShToRgbBackwardT<decltype(d)::value>(dir, dist, sh, clamped, drgb_in, dsh, dmean); });
}

}  // namespace carf::splat
