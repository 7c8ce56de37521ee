#include "carf/colmap/camera_models.h"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <random>

#include "carf/colmap/camera.h"
#include "carf/core/error.h"
#include "model_factory.h"

namespace carf::colmap {
namespace {

// Typed tests over every model of the X-macro list.
template <typename Model>
class CameraModelTest : public ::testing::Test {};
using AllModels = ::testing::Types<SimplePinholeModel, PinholeModel, SimpleRadialModel, RadialModel, OpenCVModel,
                                   OpenCVFisheyeModel, FullOpenCVModel, FOVModel, SimpleRadialFisheyeModel,
                                   RadialFisheyeModel, ThinPrismFisheyeModel>;
TYPED_TEST_SUITE(CameraModelTest, AllModels);

// The typed list above must name every model of the runtime table.
template <typename... Ts>
constexpr size_t TypeCount(::testing::Types<Ts...>*) { return sizeof...(Ts); }
TEST(CameraModels, TypedListCoversEveryModel) {
  EXPECT_EQ(TypeCount(static_cast<AllModels*>(nullptr)), AllCameraModelIds().size());
}

TYPED_TEST(CameraModelTest, UnprojectInvertsProjection) {
  std::mt19937_64 rng(static_cast<uint64_t>(TypeParam::kId) + 1);
  const auto params = testing::SampleParams(TypeParam::kId, rng);
  ASSERT_EQ(static_cast<int>(params.size()), TypeParam::kNumParams);
  for (double u = -0.5; u <= 0.5; u += 0.125) {
    for (double v = -0.4; v <= 0.4; v += 0.1) {
      double x, y, u2, v2;
      TypeParam::ImgFromCam(params.data(), u, v, &x, &y);
      TypeParam::CamFromImg(params.data(), x, y, &u2, &v2);
      EXPECT_NEAR(u2, u, 1e-7) << TypeParam::kName << " at " << u << "," << v;
      EXPECT_NEAR(v2, v, 1e-7) << TypeParam::kName << " at " << u << "," << v;
    }
  }
}

TYPED_TEST(CameraModelTest, NameIdAndParamCountAgreeWithRuntimeTables) {
  EXPECT_EQ(CameraModelIdFromName(TypeParam::kName), TypeParam::kId);
  EXPECT_EQ(CameraModelName(TypeParam::kId), TypeParam::kName);
  EXPECT_EQ(CameraModelNumParams(TypeParam::kId), TypeParam::kNumParams);
  // the info string lists exactly kNumParams names
  const std::string info = TypeParam::kParamsInfo;
  EXPECT_EQ(std::count(info.begin(), info.end(), ',') + 1, TypeParam::kNumParams);
}

TYPED_TEST(CameraModelTest, ZeroDistortionEqualsPinhole) {
  if (TypeParam::kId == CameraModelId::kFOV || TypeParam::kId == CameraModelId::kThinPrismFisheye ||
      TypeParam::kId == CameraModelId::kOpenCVFisheye || TypeParam::kId == CameraModelId::kSimpleRadialFisheye ||
      TypeParam::kId == CameraModelId::kRadialFisheye) {
    return;  // fisheye/FOV models are not pinhole at zero coefficients
  }
  std::vector<double> p(TypeParam::kNumParams, 0.0);
  const bool single = TypeParam::kId == CameraModelId::kSimplePinhole ||
                      TypeParam::kId == CameraModelId::kSimpleRadial || TypeParam::kId == CameraModelId::kRadial;
  if (single) {
    p[0] = 500; p[1] = 320; p[2] = 240;
  } else {
    p[0] = 500; p[1] = 510; p[2] = 320; p[3] = 240;
  }
  double x, y;
  TypeParam::ImgFromCam(p.data(), 0.2, -0.1, &x, &y);
  EXPECT_NEAR(x, 500 * 0.2 + 320, 1e-12);
  EXPECT_NEAR(y, (single ? 500 : 510) * -0.1 + 240, 1e-12);
}

// Independent reference: OpenCV's own projection for the models it shares.
void ExpectMatchesOpenCV(CameraModelId id, const std::vector<double>& params, const cv::Mat& dist, bool fisheye) {
  const double fx = params[0], fy = id == CameraModelId::kSimpleRadial || id == CameraModelId::kRadial ? params[0] : params[1];
  const double cx = id == CameraModelId::kSimpleRadial || id == CameraModelId::kRadial ? params[1] : params[2];
  const double cy = id == CameraModelId::kSimpleRadial || id == CameraModelId::kRadial ? params[2] : params[3];
  const cv::Matx33d k(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  std::vector<cv::Point3d> pts;
  for (double u = -0.6; u <= 0.6; u += 0.2)
    for (double v = -0.45; v <= 0.45; v += 0.15) pts.emplace_back(u, v, 1.0);
  std::vector<cv::Point2d> proj;
  const cv::Vec3d rvec(0, 0, 0), tvec(0, 0, 0);
  if (fisheye) {
    cv::fisheye::projectPoints(pts, proj, rvec, tvec, k, dist);
  } else {
    cv::projectPoints(pts, rvec, tvec, k, dist, proj);
  }
  for (size_t i = 0; i < pts.size(); ++i) {
    double x, y;
    CameraModelImgFromCam(id, params.data(), pts[i].x, pts[i].y, &x, &y);
    EXPECT_NEAR(x, proj[i].x, 1e-6) << CameraModelName(id);
    EXPECT_NEAR(y, proj[i].y, 1e-6) << CameraModelName(id);
  }
}

TEST(CameraModels, MatchOpenCVProjection) {
  std::mt19937_64 rng(7);
  {
    const auto p = testing::SampleParams(CameraModelId::kSimpleRadial, rng);
    ExpectMatchesOpenCV(CameraModelId::kSimpleRadial, p, (cv::Mat_<double>(1, 4) << p[3], 0, 0, 0), false);
  }
  {
    const auto p = testing::SampleParams(CameraModelId::kRadial, rng);
    ExpectMatchesOpenCV(CameraModelId::kRadial, p, (cv::Mat_<double>(1, 4) << p[3], p[4], 0, 0), false);
  }
  {
    const auto p = testing::SampleParams(CameraModelId::kOpenCV, rng);
    ExpectMatchesOpenCV(CameraModelId::kOpenCV, p, (cv::Mat_<double>(1, 4) << p[4], p[5], p[6], p[7]), false);
  }
  {
    // OpenCV's rational model uses the same coefficient order (k1 k2 p1 p2 k3 k4 k5 k6).
    const auto p = testing::SampleParams(CameraModelId::kFullOpenCV, rng);
    ExpectMatchesOpenCV(CameraModelId::kFullOpenCV, p,
                        (cv::Mat_<double>(1, 8) << p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11]), false);
  }
  {
    const auto p = testing::SampleParams(CameraModelId::kOpenCVFisheye, rng);
    ExpectMatchesOpenCV(CameraModelId::kOpenCVFisheye, p, (cv::Mat_<double>(1, 4) << p[4], p[5], p[6], p[7]), true);
  }
}

TEST(CameraModels, FovAndThinPrismAgainstClosedForm) {
  // FOV: x = fx * u * atan(2 r tan(w/2)) / (r w) + cx
  const std::vector<double> fov = {500, 510, 320, 240, 0.9};
  const double u = 0.3, v = -0.2, r = std::hypot(u, v);
  const double factor = std::atan(2 * r * std::tan(0.9 / 2)) / (r * 0.9);
  double x, y;
  FOVModel::ImgFromCam(fov.data(), u, v, &x, &y);
  EXPECT_NEAR(x, 500 * u * factor + 320, 1e-9);
  EXPECT_NEAR(y, 510 * v * factor + 240, 1e-9);
  // Thin prism fisheye with only sx1: x = fx * (theta u / r + sx1 * theta^2) + cx
  std::vector<double> tp(12, 0.0);
  tp[0] = 500; tp[1] = 510; tp[2] = 320; tp[3] = 240; tp[10] = 0.01;
  ThinPrismFisheyeModel::ImgFromCam(tp.data(), u, v, &x, &y);
  const double theta = std::atan(r);
  EXPECT_NEAR(x, 500 * (theta * u / r + 0.01 * theta * theta) + 320, 1e-9);
  EXPECT_NEAR(y, 510 * (theta * v / r) + 240, 1e-9);
}

TEST(CameraModels, UnknownNamesAndIdsAreInputErrors) {
  EXPECT_THROW(CameraModelIdFromName("PINHOLE_PLUS"), InputError);
  EXPECT_THROW(CameraModelName(static_cast<CameraModelId>(42)), InputError);
  EXPECT_FALSE(IsValidCameraModelId(11));
  EXPECT_TRUE(IsValidCameraModelId(10));
  EXPECT_EQ(AllCameraModelIds().size(), 11u);
}

TEST(Camera, PinholeAccessorsAndCheck) {
  Camera c = Camera::Pinhole(1, 640, 480, 500, 510, 320, 240);
  EXPECT_TRUE(c.IsUndistorted());
  EXPECT_DOUBLE_EQ(c.FocalY(), 510);
  EXPECT_DOUBLE_EQ(c.CalibrationMatrix()(0, 2), 320);
  const Eigen::Vector2d px = c.ImgFromCam({0.1, 0.2});
  EXPECT_NEAR(px.x(), 370, 1e-12);
  EXPECT_NEAR(px.y(), 342, 1e-12);
  EXPECT_NEAR((c.CamFromImg(px) - Eigen::Vector2d(0.1, 0.2)).norm(), 0, 1e-12);
  EXPECT_NO_THROW(c.Check());
  c.params.pop_back();
  EXPECT_THROW(c.Check(), InputError);
  Camera s;
  s.camera_id = 2;
  s.model_id = CameraModelId::kSimpleRadial;
  s.width = 10;
  s.height = 10;
  s.params = {100, 5, 6, 0.1};
  EXPECT_DOUBLE_EQ(s.FocalY(), 100);
  EXPECT_DOUBLE_EQ(s.PrincipalX(), 5);
  EXPECT_DOUBLE_EQ(s.PrincipalY(), 6);
  EXPECT_FALSE(s.IsUndistorted());
}

}  // namespace
}  // namespace carf::colmap
