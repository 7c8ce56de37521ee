// Projection of one 3D Gaussian to the image (EWA splatting) and its exact
// backward, templated on the scalar type so the tests can check the
// hand-written derivatives against finite differences in double precision.
//
// Conventions (docs/rasterizer.md; the Inria reference rasterizer's):
//   - quaternions are (w, x, y, z); the forward normalises them, the backward
//     returns the gradient with respect to the raw (unnormalised) values;
//   - Sigma = R diag(s^2) R^T with s = exp(log_scales);
//   - t = cam_from_world_rotation * mean + cam_from_world_translation (+Z forward);
//     culled when t.z <= 0.2;
//   - the EWA Jacobian clamps t.x/t.z and t.y/t.z to +-1.3 * (W/2)/fx (resp. H/2/fy);
//   - cov2 = J W Sigma W^T J^T + 0.3 I (0.3 px dilation);
//   - mean2d = (fx t.x/t.z + cx - 0.5, fy t.y/t.z + cy - 0.5) with COLMAP's
//     (cx, cy) (pixel centres at +0.5), so pixel (i, j) is sampled at (i, j);
//   - radius = ceil(3 sqrt(lambda_max)), lambda from mid +- sqrt(max(0.1, mid^2 - det)).
//
// Matrices are row-major arrays. A symmetric 2x2 matrix is (a, b, c) =
// [[a, b], [b, c]]; its gradient is taken with respect to those three scalars
// (b counts once although it appears twice in the matrix).
#pragma once

#include <cmath>

#include "carf/splat/math/host_device.h"

namespace carf::splat {

inline constexpr double kNearPlane = 0.2;
inline constexpr double kCovarianceDilation = 0.3;
inline constexpr double kFrustumClampFactor = 1.3;

// ---- quaternion -> rotation ------------------------------------------------

// Normalises q (w, x, y, z) into qn; returns the norm (>= 1e-20).
template <typename T>
CARF_HOST_DEVICE inline T NormalizeQuaternion(const T q[4], T qn[4]) {
  T n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  T n = std::sqrt(n2);
  if (!(n > T(1e-20))) n = T(1e-20);
  for (int i = 0; i < 4; ++i) qn[i] = q[i] / n;
  return n;
}

template <typename T>
CARF_HOST_DEVICE inline void RotationFromUnitQuaternion(const T q[4], T R[9]) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  R[0] = T(1) - T(2) * (y * y + z * z);
  R[1] = T(2) * (x * y - w * z);
  R[2] = T(2) * (x * z + w * y);
  R[3] = T(2) * (x * y + w * z);
  R[4] = T(1) - T(2) * (x * x + z * z);
  R[5] = T(2) * (y * z - w * x);
  R[6] = T(2) * (x * z - w * y);
  R[7] = T(2) * (y * z + w * x);
  R[8] = T(1) - T(2) * (x * x + y * y);
}

// dL/dq (unit q) from dL/dR.
template <typename T>
CARF_HOST_DEVICE inline void RotationFromUnitQuaternionBackward(const T q[4], const T G[9], T dq[4]) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  dq[0] = T(2) * (-z * G[1] + y * G[2] + z * G[3] - x * G[5] - y * G[6] + x * G[7]);
  dq[1] = T(2) * (y * G[1] + z * G[2] + y * G[3] - T(2) * x * G[4] - w * G[5] + z * G[6] + w * G[7] -
                  T(2) * x * G[8]);
  dq[2] = T(2) * (-T(2) * y * G[0] + x * G[1] + w * G[2] + x * G[3] + z * G[5] - w * G[6] + z * G[7] -
                  T(2) * y * G[8]);
  dq[3] = T(2) * (-T(2) * z * G[0] - w * G[1] + x * G[2] + w * G[3] - T(2) * z * G[4] + y * G[5] +
                  x * G[6] + y * G[7]);
}

// dL/dq_raw from dL/dq_unit: (I - qn qn^T) g / |q|.
template <typename T>
CARF_HOST_DEVICE inline void NormalizeQuaternionBackward(const T qn[4], T norm, const T g[4], T dq_raw[4]) {
  const T dot = qn[0] * g[0] + qn[1] * g[1] + qn[2] * g[2] + qn[3] * g[3];
  for (int i = 0; i < 4; ++i) dq_raw[i] = (g[i] - qn[i] * dot) / norm;
}

// ---- 3D covariance ---------------------------------------------------------

// Sigma (full 3x3) = M M^T with M = R diag(s).
template <typename T>
CARF_HOST_DEVICE inline void Covariance3D(const T s[3], const T R[9], T Sigma[9]) {
  T M[9];
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) M[i * 3 + k] = R[i * 3 + k] * s[k];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      Sigma[i * 3 + j] = M[i * 3 + 0] * M[j * 3 + 0] + M[i * 3 + 1] * M[j * 3 + 1] + M[i * 3 + 2] * M[j * 3 + 2];
}

// From dL/dSigma (full, symmetric) to dL/ds and dL/dR.
template <typename T>
CARF_HOST_DEVICE inline void Covariance3DBackward(const T s[3], const T R[9], const T dSigma[9], T ds[3],
                                                  T dR[9]) {
  T M[9];
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) M[i * 3 + k] = R[i * 3 + k] * s[k];
  // dL/dM = (G + G^T) M.
  T dM[9];
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      T acc = T(0);
      for (int j = 0; j < 3; ++j) acc += (dSigma[i * 3 + j] + dSigma[j * 3 + i]) * M[j * 3 + k];
      dM[i * 3 + k] = acc;
    }
  for (int k = 0; k < 3; ++k) ds[k] = dM[0 * 3 + k] * R[0 * 3 + k] + dM[1 * 3 + k] * R[1 * 3 + k] + dM[2 * 3 + k] * R[2 * 3 + k];
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) dR[i * 3 + k] = dM[i * 3 + k] * s[k];
}

// ---- camera ----------------------------------------------------------------

// Pinhole intrinsics and pose in the scalar type of the computation.
template <typename T>
struct PinholeView {
  T fx, fy, cx, cy;
  T limit_x, limit_y;  // kFrustumClampFactor * (W/2)/fx, (H/2)/fy
  T R[9];              // cam_from_world rotation, row-major
  T t[3];              // cam_from_world translation
  T center[3];         // camera centre in world coordinates (-R^T t)
};

template <typename T>
CARF_HOST_DEVICE inline void TransformToCamera(const PinholeView<T>& v, const T p[3], T out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = v.R[i * 3 + 0] * p[0] + v.R[i * 3 + 1] * p[1] + v.R[i * 3 + 2] * p[2] + v.t[i];
}

template <typename T>
CARF_HOST_DEVICE inline void ProjectMean(const PinholeView<T>& v, const T tc[3], T mean2d[2]) {
  mean2d[0] = v.fx * tc[0] / tc[2] + v.cx - T(0.5);
  mean2d[1] = v.fy * tc[1] / tc[2] + v.cy - T(0.5);
}

// The clamped EWA Jacobian J (2x3, row-major; J[1] = J[3] = 0).
template <typename T>
CARF_HOST_DEVICE inline void EwaJacobian(const PinholeView<T>& v, const T tc[3], T J[6], bool clamped[2]) {
  const T tz = tc[2];
  T rx = tc[0] / tz, ry = tc[1] / tz;
  clamped[0] = rx < -v.limit_x || rx > v.limit_x;
  clamped[1] = ry < -v.limit_y || ry > v.limit_y;
  rx = rx < -v.limit_x ? -v.limit_x : (rx > v.limit_x ? v.limit_x : rx);
  ry = ry < -v.limit_y ? -v.limit_y : (ry > v.limit_y ? v.limit_y : ry);
  J[0] = v.fx / tz;
  J[1] = T(0);
  J[2] = -v.fx * rx / tz;
  J[3] = T(0);
  J[4] = v.fy / tz;
  J[5] = -v.fy * ry / tz;
}

// cov2 (a, b, c) = Tm Sigma Tm^T + 0.3 I with Tm = J R (2x3).
template <typename T>
CARF_HOST_DEVICE inline void ProjectCovariance(const PinholeView<T>& v, const T J[6], const T Sigma[9], T Tm[6],
                                               T cov2[3]) {
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k)
      Tm[i * 3 + k] = J[i * 3 + 0] * v.R[0 * 3 + k] + J[i * 3 + 1] * v.R[1 * 3 + k] + J[i * 3 + 2] * v.R[2 * 3 + k];
  T TS[6];  // Tm Sigma
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k)
      TS[i * 3 + k] = Tm[i * 3 + 0] * Sigma[0 * 3 + k] + Tm[i * 3 + 1] * Sigma[1 * 3 + k] + Tm[i * 3 + 2] * Sigma[2 * 3 + k];
  const T a = TS[0] * Tm[0] + TS[1] * Tm[1] + TS[2] * Tm[2];
  const T b = TS[0] * Tm[3] + TS[1] * Tm[4] + TS[2] * Tm[5];
  const T c = TS[3] * Tm[3] + TS[4] * Tm[4] + TS[5] * Tm[5];
  cov2[0] = a + T(kCovarianceDilation);
  cov2[1] = b;
  cov2[2] = c + T(kCovarianceDilation);
}

// Inverse of the 2D covariance and the pixel radius; false when degenerate
// (det <= 0), which culls the Gaussian.
template <typename T>
CARF_HOST_DEVICE inline bool ConicAndRadius(const T cov2[3], T conic[3], int* radius) {
  const T det = cov2[0] * cov2[2] - cov2[1] * cov2[1];
  if (!(det > T(0))) return false;
  const T inv = T(1) / det;
  conic[0] = cov2[2] * inv;
  conic[1] = -cov2[1] * inv;
  conic[2] = cov2[0] * inv;
  const T mid = T(0.5) * (cov2[0] + cov2[2]);
  T disc = mid * mid - det;
  disc = disc > T(0.1) ? disc : T(0.1);
  const T root = std::sqrt(disc);
  const T l1 = mid + root, l2 = mid - root;
  const T lmax = l1 > l2 ? l1 : l2;
  *radius = static_cast<int>(std::ceil(T(3) * std::sqrt(lmax)));
  return true;
}

// Tile rectangle [min, max) touched by a Gaussian (the reference's getRect:
// truncation toward zero, clamped to the grid).
template <typename T>
CARF_HOST_DEVICE inline void TileRect(const T mean2d[2], int radius, int tiles_x, int tiles_y, int rect_min[2],
                                      int rect_max[2], int tile = 16) {
  const int grid[2] = {tiles_x, tiles_y};
  for (int i = 0; i < 2; ++i) {
    int lo = static_cast<int>((mean2d[i] - T(radius)) / T(tile));
    int hi = static_cast<int>((mean2d[i] + T(radius) + T(tile - 1)) / T(tile));
    lo = lo < 0 ? 0 : lo;
    hi = hi < 0 ? 0 : hi;
    rect_min[i] = lo < grid[i] ? lo : grid[i];
    rect_max[i] = hi < grid[i] ? hi : grid[i];
  }
}

// ---- backward ----------------------------------------------------------------

// dL/dcov2 from dL/dconic.
template <typename T>
CARF_HOST_DEVICE inline void ConicBackward(const T cov2[3], const T dconic[3], T dcov2[3]) {
  const T a = cov2[0], b = cov2[1], c = cov2[2];
  const T det = a * c - b * b;
  const T inv2 = T(1) / (det * det);
  const T gA = dconic[0], gB = dconic[1], gC = dconic[2];
  dcov2[0] = (-c * c * gA + b * c * gB - b * b * gC) * inv2;
  dcov2[1] = (T(2) * b * c * gA - (det + T(2) * b * b) * gB + T(2) * a * b * gC) * inv2;
  dcov2[2] = (-b * b * gA + a * b * gB - a * a * gC) * inv2;
}

// From dL/dcov2 to dL/dSigma (full symmetric 3x3) and dL/dJ (2x3).
template <typename T>
CARF_HOST_DEVICE inline void ProjectCovarianceBackward(const PinholeView<T>& v, const T Tm[6], const T Sigma[9],
                                                       const T dcov2[3], T dSigma[9], T dJ[6]) {
  // Full symmetric gradient of cov2: the off-diagonal scalar's share is split.
  const T G[4] = {dcov2[0], T(0.5) * dcov2[1], T(0.5) * dcov2[1], dcov2[2]};
  T GT[6];  // G Tm (2x3)
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k) GT[i * 3 + k] = G[i * 2 + 0] * Tm[0 * 3 + k] + G[i * 2 + 1] * Tm[1 * 3 + k];
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) dSigma[j * 3 + k] = Tm[0 * 3 + j] * GT[0 * 3 + k] + Tm[1 * 3 + j] * GT[1 * 3 + k];
  // dL/dTm = 2 G Tm Sigma.
  T dTm[6];
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k)
      dTm[i * 3 + k] = T(2) * (GT[i * 3 + 0] * Sigma[0 * 3 + k] + GT[i * 3 + 1] * Sigma[1 * 3 + k] +
                               GT[i * 3 + 2] * Sigma[2 * 3 + k]);
  // Tm = J R  =>  dJ = dTm R^T.
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j)
      dJ[i * 3 + j] = dTm[i * 3 + 0] * v.R[j * 3 + 0] + dTm[i * 3 + 1] * v.R[j * 3 + 1] + dTm[i * 3 + 2] * v.R[j * 3 + 2];
}

// Adds dL/dt (camera-frame mean) from dL/dJ. A clamped ratio is constant in
// its own coordinate, so only t.z carries its gradient (the exact derivative).
template <typename T>
CARF_HOST_DEVICE inline void EwaJacobianBackward(const PinholeView<T>& v, const T tc[3], const bool clamped[2],
                                                 const T dJ[6], T dt[3]) {
  const T tz = tc[2], iz = T(1) / tz, iz2 = iz * iz;
  // J00 = fx/tz, J11 = fy/tz.
  dt[2] += -v.fx * iz2 * dJ[0] - v.fy * iz2 * dJ[4];
  // J02 = -fx r_x / tz with r_x = tx/tz (free) or +-limit (clamped).
  if (!clamped[0]) {
    dt[0] += -v.fx * iz2 * dJ[2];
    dt[2] += T(2) * v.fx * tc[0] * iz2 * iz * dJ[2];
  } else {
    const T rx = tc[0] * iz < T(0) ? -v.limit_x : v.limit_x;
    dt[2] += v.fx * rx * iz2 * dJ[2];
  }
  if (!clamped[1]) {
    dt[1] += -v.fy * iz2 * dJ[5];
    dt[2] += T(2) * v.fy * tc[1] * iz2 * iz * dJ[5];
  } else {
    const T ry = tc[1] * iz < T(0) ? -v.limit_y : v.limit_y;
    dt[2] += v.fy * ry * iz2 * dJ[5];
  }
}

// Adds dL/dt from dL/dmean2d (pixels).
template <typename T>
CARF_HOST_DEVICE inline void ProjectMeanBackward(const PinholeView<T>& v, const T tc[3], const T dmean2d[2], T dt[3]) {
  const T iz = T(1) / tc[2];
  dt[0] += v.fx * iz * dmean2d[0];
  dt[1] += v.fy * iz * dmean2d[1];
  dt[2] += -(v.fx * tc[0] * dmean2d[0] + v.fy * tc[1] * dmean2d[1]) * iz * iz;
}

}  // namespace carf::splat
