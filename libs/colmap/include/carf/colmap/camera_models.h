// COLMAP camera models (the 11 models of COLMAP 3.8), one struct each.
//
// Conventions (COLMAP's): image coordinates have the upper-left image corner
// at (0, 0), so the centre of the upper-left pixel is (0.5, 0.5). "Cam" points
// are normalised camera coordinates (u, v) = (X/Z, Y/Z), +Z forward, +Y down.
//
// Each model provides, templated on the scalar type (so tests can check with
// any precision and later code can use autodiff types):
//   ImgFromCam(params, u, v, &x, &y)   project a normalised point
//   CamFromImg(params, x, y, &u, &v)   unproject (iterative for distortions)
// The X-macro CARF_CAMERA_MODELS drives the runtime switch and the typed tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace carf::colmap {

enum class CameraModelId : int {
  kInvalid = -1,
  kSimplePinhole = 0,
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
  kOpenCVFisheye = 5,
  kFullOpenCV = 6,
  kFOV = 7,
  kSimpleRadialFisheye = 8,
  kRadialFisheye = 9,
  kThinPrismFisheye = 10,
};

namespace detail {

// Newton iteration that inverts x = p + distortion(p) for the models whose
// distortion is given in normalised coordinates (numeric Jacobian, as COLMAP).
template <typename Model, typename T>
void IterativeUndistortion(const T* extra, T* u, T* v) {
  constexpr int kNumIterations = 100;
  constexpr double kMaxStepNorm = 1e-10;
  constexpr double kRelStepSize = 1e-6;
  const T x0 = *u, y0 = *v;
  T x = *u, y = *v;
  for (int i = 0; i < kNumIterations; ++i) {
    const T step0 = std::max(T(std::numeric_limits<double>::epsilon()), std::abs(T(kRelStepSize) * x));
    const T step1 = std::max(T(std::numeric_limits<double>::epsilon()), std::abs(T(kRelStepSize) * y));
    T dx, dy, dx0b, dy0b, dx0f, dy0f, dx1b, dy1b, dx1f, dy1f;
    Model::Distortion(extra, x, y, &dx, &dy);
    Model::Distortion(extra, x - step0, y, &dx0b, &dy0b);
    Model::Distortion(extra, x + step0, y, &dx0f, &dy0f);
    Model::Distortion(extra, x, y - step1, &dx1b, &dy1b);
    Model::Distortion(extra, x, y + step1, &dx1f, &dy1f);
    // J = I + d(distortion)/dp
    const T j00 = T(1) + (dx0f - dx0b) / (T(2) * step0);
    const T j01 = (dx1f - dx1b) / (T(2) * step1);
    const T j10 = (dy0f - dy0b) / (T(2) * step0);
    const T j11 = T(1) + (dy1f - dy1b) / (T(2) * step1);
    const T rx = x + dx - x0;
    const T ry = y + dy - y0;
    const T det = j00 * j11 - j01 * j10;
    if (det == T(0)) break;
    const T sx = (j11 * rx - j01 * ry) / det;
    const T sy = (-j10 * rx + j00 * ry) / det;
    x -= sx;
    y -= sy;
    if (sx * sx + sy * sy < T(kMaxStepNorm)) break;
  }
  *u = x;
  *v = y;
}

// Fisheye radial map shared by the OpenCV-fisheye family:
// theta_d = theta * (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
template <typename T>
void FisheyeDistortion(T k1, T k2, T k3, T k4, T u, T v, T* du, T* dv) {
  const T r = std::sqrt(u * u + v * v);
  if (r > T(std::numeric_limits<double>::epsilon())) {
    const T theta = std::atan(r);
    const T t2 = theta * theta;
    const T thetad = theta * (T(1) + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
    *du = u * thetad / r - u;
    *dv = v * thetad / r - v;
  } else {
    *du = T(0);
    *dv = T(0);
  }
}

}  // namespace detail

// Models with a single focal length f and principal point (cx, cy) at
// params[0..2], extra parameters from params[3]; "two focal" models have
// fx, fy, cx, cy at params[0..3], extras from params[4].
#define CARF_SINGLE_FOCAL_PROJECTION                                                \
  template <typename T>                                                             \
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) {                        \
    T du, dv;                                                                       \
    Distortion(p + 3, u, v, &du, &dv);                                              \
    *x = p[0] * (u + du) + p[1];                                                    \
    *y = p[0] * (v + dv) + p[2];                                                    \
  }                                                                                 \
  template <typename T>                                                             \
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) {                        \
    *u = (x - p[1]) / p[0];                                                         \
    *v = (y - p[2]) / p[0];                                                         \
    detail::IterativeUndistortion<Self>(p + 3, u, v);                               \
  }
#define CARF_TWO_FOCAL_PROJECTION                                                   \
  template <typename T>                                                             \
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) {                        \
    T du, dv;                                                                       \
    Distortion(p + 4, u, v, &du, &dv);                                              \
    *x = p[0] * (u + du) + p[2];                                                    \
    *y = p[1] * (v + dv) + p[3];                                                    \
  }                                                                                 \
  template <typename T>                                                             \
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) {                        \
    *u = (x - p[2]) / p[0];                                                         \
    *v = (y - p[3]) / p[1];                                                         \
    detail::IterativeUndistortion<Self>(p + 4, u, v);                               \
  }

// f, cx, cy
struct SimplePinholeModel {
  using Self = SimplePinholeModel;
  static constexpr CameraModelId kId = CameraModelId::kSimplePinhole;
  static constexpr const char* kName = "SIMPLE_PINHOLE";
  static constexpr int kNumParams = 3;
  static constexpr const char* kParamsInfo = "f, cx, cy";
  template <typename T> static void Distortion(const T*, T, T, T* du, T* dv) { *du = T(0); *dv = T(0); }
  template <typename T>
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) { *x = p[0] * u + p[1]; *y = p[0] * v + p[2]; }
  template <typename T>
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) { *u = (x - p[1]) / p[0]; *v = (y - p[2]) / p[0]; }
};

// fx, fy, cx, cy
struct PinholeModel {
  using Self = PinholeModel;
  static constexpr CameraModelId kId = CameraModelId::kPinhole;
  static constexpr const char* kName = "PINHOLE";
  static constexpr int kNumParams = 4;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy";
  template <typename T> static void Distortion(const T*, T, T, T* du, T* dv) { *du = T(0); *dv = T(0); }
  template <typename T>
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) { *x = p[0] * u + p[2]; *y = p[1] * v + p[3]; }
  template <typename T>
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) { *u = (x - p[2]) / p[0]; *v = (y - p[3]) / p[1]; }
};

// f, cx, cy, k  — radial k*r^2
struct SimpleRadialModel {
  using Self = SimpleRadialModel;
  static constexpr CameraModelId kId = CameraModelId::kSimpleRadial;
  static constexpr const char* kName = "SIMPLE_RADIAL";
  static constexpr int kNumParams = 4;
  static constexpr const char* kParamsInfo = "f, cx, cy, k";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T radial = e[0] * (u * u + v * v);
    *du = u * radial;
    *dv = v * radial;
  }
  CARF_SINGLE_FOCAL_PROJECTION
};

// f, cx, cy, k1, k2  — radial k1*r^2 + k2*r^4
struct RadialModel {
  using Self = RadialModel;
  static constexpr CameraModelId kId = CameraModelId::kRadial;
  static constexpr const char* kName = "RADIAL";
  static constexpr int kNumParams = 5;
  static constexpr const char* kParamsInfo = "f, cx, cy, k1, k2";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T r2 = u * u + v * v;
    const T radial = e[0] * r2 + e[1] * r2 * r2;
    *du = u * radial;
    *dv = v * radial;
  }
  CARF_SINGLE_FOCAL_PROJECTION
};

// fx, fy, cx, cy, k1, k2, p1, p2  — OpenCV's radial + tangential model
struct OpenCVModel {
  using Self = OpenCVModel;
  static constexpr CameraModelId kId = CameraModelId::kOpenCV;
  static constexpr const char* kName = "OPENCV";
  static constexpr int kNumParams = 8;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, p1, p2";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T k1 = e[0], k2 = e[1], p1 = e[2], p2 = e[3];
    const T u2 = u * u, uv = u * v, v2 = v * v, r2 = u2 + v2;
    const T radial = k1 * r2 + k2 * r2 * r2;
    *du = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2);
    *dv = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2);
  }
  CARF_TWO_FOCAL_PROJECTION
};

// fx, fy, cx, cy, k1, k2, k3, k4  — OpenCV's fisheye (equidistant) model
struct OpenCVFisheyeModel {
  using Self = OpenCVFisheyeModel;
  static constexpr CameraModelId kId = CameraModelId::kOpenCVFisheye;
  static constexpr const char* kName = "OPENCV_FISHEYE";
  static constexpr int kNumParams = 8;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, k3, k4";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    detail::FisheyeDistortion(e[0], e[1], e[2], e[3], u, v, du, dv);
  }
  CARF_TWO_FOCAL_PROJECTION
};

// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6  — OpenCV's rational model
struct FullOpenCVModel {
  using Self = FullOpenCVModel;
  static constexpr CameraModelId kId = CameraModelId::kFullOpenCV;
  static constexpr const char* kName = "FULL_OPENCV";
  static constexpr int kNumParams = 12;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T k1 = e[0], k2 = e[1], p1 = e[2], p2 = e[3], k3 = e[4], k4 = e[5], k5 = e[6], k6 = e[7];
    const T u2 = u * u, uv = u * v, v2 = v * v, r2 = u2 + v2, r4 = r2 * r2, r6 = r4 * r2;
    const T radial = (T(1) + k1 * r2 + k2 * r4 + k3 * r6) / (T(1) + k4 * r2 + k5 * r4 + k6 * r6);
    *du = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2) - u;
    *dv = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2) - v;
  }
  CARF_TWO_FOCAL_PROJECTION
};

// fx, fy, cx, cy, omega  — field-of-view model (Devernay & Faugeras); closed-form inverse
struct FOVModel {
  using Self = FOVModel;
  static constexpr CameraModelId kId = CameraModelId::kFOV;
  static constexpr const char* kName = "FOV";
  static constexpr int kNumParams = 5;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, omega";
  // Returns the distorted point (not the offset) scale: p_d = p * factor.
  template <typename T>
  static T DistortFactor(T omega, T r2) {
    constexpr double kEps = 1e-4;
    const T w2 = omega * omega;
    if (w2 < T(kEps)) return (w2 * r2) / T(3) - w2 / T(12) + T(1);  // Taylor in omega
    const T th = std::tan(omega / T(2));
    if (r2 < T(kEps)) return (T(-2) * th * (T(4) * r2 * th * th - T(3))) / (T(3) * omega);  // Taylor in r
    const T r = std::sqrt(r2);
    return std::atan(r * T(2) * th) / (r * omega);
  }
  template <typename T>
  static T UndistortFactor(T omega, T r2) {
    constexpr double kEps = 1e-4;
    const T w2 = omega * omega;
    if (w2 < T(kEps)) return (w2 * r2) / T(3) - w2 / T(12) + T(1);
    if (r2 < T(kEps)) return (omega * (w2 * r2 + T(3))) / (T(6) * std::tan(omega / T(2)));
    const T r = std::sqrt(r2);
    return std::tan(r * omega) / (r * T(2) * std::tan(omega / T(2)));
  }
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T f = DistortFactor(e[0], u * u + v * v);
    *du = u * f - u;
    *dv = v * f - v;
  }
  template <typename T>
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) {
    const T f = DistortFactor(p[4], u * u + v * v);
    *x = p[0] * (u * f) + p[2];
    *y = p[1] * (v * f) + p[3];
  }
  template <typename T>
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) {
    const T uu = (x - p[2]) / p[0], vv = (y - p[3]) / p[1];
    const T f = UndistortFactor(p[4], uu * uu + vv * vv);
    *u = uu * f;
    *v = vv * f;
  }
};

// f, cx, cy, k  — fisheye with one radial coefficient
struct SimpleRadialFisheyeModel {
  using Self = SimpleRadialFisheyeModel;
  static constexpr CameraModelId kId = CameraModelId::kSimpleRadialFisheye;
  static constexpr const char* kName = "SIMPLE_RADIAL_FISHEYE";
  static constexpr int kNumParams = 4;
  static constexpr const char* kParamsInfo = "f, cx, cy, k";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    detail::FisheyeDistortion(e[0], T(0), T(0), T(0), u, v, du, dv);
  }
  CARF_SINGLE_FOCAL_PROJECTION
};

// f, cx, cy, k1, k2  — fisheye with two radial coefficients
struct RadialFisheyeModel {
  using Self = RadialFisheyeModel;
  static constexpr CameraModelId kId = CameraModelId::kRadialFisheye;
  static constexpr const char* kName = "RADIAL_FISHEYE";
  static constexpr int kNumParams = 5;
  static constexpr const char* kParamsInfo = "f, cx, cy, k1, k2";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    detail::FisheyeDistortion(e[0], e[1], T(0), T(0), u, v, du, dv);
  }
  CARF_SINGLE_FOCAL_PROJECTION
};

// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1  — Weng et al.'s thin prism
// model applied to equidistant-fisheye coordinates (theta * p / |p|).
struct ThinPrismFisheyeModel {
  using Self = ThinPrismFisheyeModel;
  static constexpr CameraModelId kId = CameraModelId::kThinPrismFisheye;
  static constexpr const char* kName = "THIN_PRISM_FISHEYE";
  static constexpr int kNumParams = 12;
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1";
  template <typename T>
  static void Distortion(const T* e, T u, T v, T* du, T* dv) {
    const T k1 = e[0], k2 = e[1], p1 = e[2], p2 = e[3], k3 = e[4], k4 = e[5], sx1 = e[6], sy1 = e[7];
    const T u2 = u * u, uv = u * v, v2 = v * v, r2 = u2 + v2, r4 = r2 * r2, r6 = r4 * r2, r8 = r6 * r2;
    const T radial = k1 * r2 + k2 * r4 + k3 * r6 + k4 * r8;
    *du = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2) + sx1 * r2;
    *dv = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2) + sy1 * r2;
  }
  template <typename T>
  static void ImgFromCam(const T* p, T u, T v, T* x, T* y) {
    const T r = std::sqrt(u * u + v * v);
    T uu = u, vv = v;
    if (r > T(std::numeric_limits<double>::epsilon())) {
      const T theta = std::atan(r);
      uu = theta * u / r;
      vv = theta * v / r;
    }
    T du, dv;
    Distortion(p + 4, uu, vv, &du, &dv);
    *x = p[0] * (uu + du) + p[2];
    *y = p[1] * (vv + dv) + p[3];
  }
  template <typename T>
  static void CamFromImg(const T* p, T x, T y, T* u, T* v) {
    *u = (x - p[2]) / p[0];
    *v = (y - p[3]) / p[1];
    detail::IterativeUndistortion<Self>(p + 4, u, v);
    const T theta = std::sqrt(*u * *u + *v * *v);
    const T theta_cos_theta = theta * std::cos(theta);
    if (theta_cos_theta > T(std::numeric_limits<double>::epsilon())) {
      const T scale = std::sin(theta) / theta_cos_theta;
      *u *= scale;
      *v *= scale;
    }
  }
};

#undef CARF_SINGLE_FOCAL_PROJECTION
#undef CARF_TWO_FOCAL_PROJECTION

// X-macro over all models; CARF_CAMERA_MODEL_CASE(Model) is defined by the user.
#define CARF_CAMERA_MODELS                        \
  CARF_CAMERA_MODEL_CASE(SimplePinholeModel)      \
  CARF_CAMERA_MODEL_CASE(PinholeModel)            \
  CARF_CAMERA_MODEL_CASE(SimpleRadialModel)       \
  CARF_CAMERA_MODEL_CASE(RadialModel)             \
  CARF_CAMERA_MODEL_CASE(OpenCVModel)             \
  CARF_CAMERA_MODEL_CASE(OpenCVFisheyeModel)      \
  CARF_CAMERA_MODEL_CASE(FullOpenCVModel)         \
  CARF_CAMERA_MODEL_CASE(FOVModel)                \
  CARF_CAMERA_MODEL_CASE(SimpleRadialFisheyeModel) \
  CARF_CAMERA_MODEL_CASE(RadialFisheyeModel)      \
  CARF_CAMERA_MODEL_CASE(ThinPrismFisheyeModel)

// Runtime helpers. Unknown ids/names throw InputError.
bool IsValidCameraModelId(int id);
CameraModelId CameraModelIdFromName(const std::string& name);  // "OPENCV" -> kOpenCV
std::string CameraModelName(CameraModelId id);
int CameraModelNumParams(CameraModelId id);
std::string CameraModelParamsInfo(CameraModelId id);
std::vector<CameraModelId> AllCameraModelIds();

void CameraModelImgFromCam(CameraModelId id, const double* params, double u, double v,
                           double* x, double* y);
void CameraModelCamFromImg(CameraModelId id, const double* params, double x, double y,
                           double* u, double* v);

}  // namespace carf::colmap
