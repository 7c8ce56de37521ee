#include "carf/masks/frame_warp.h"

#include <cmath>

#include <gtest/gtest.h>

namespace carf::masks {
namespace {

using colmap::Camera;
using colmap::CameraModelId;

Camera Make(CameraModelId model, int w, int h, std::vector<double> params) {
  Camera c;
  c.camera_id = 1;
  c.model_id = model;
  c.width = w;
  c.height = h;
  c.params = std::move(params);
  return c;
}

TEST(FrameWarp, IdenticalPinholeFramesAreIdentity) {
  const Camera a = Make(CameraModelId::kSimplePinhole, 40, 30, {50, 20, 15});
  const Camera b = Make(CameraModelId::kPinhole, 40, 30, {50, 50, 20, 15});
  const FrameWarp warp(a, b);
  EXPECT_TRUE(warp.identity());
  MaskImage m(40, 30);
  m.at(3, 4) = 200;
  EXPECT_EQ(warp.Apply(m).pixels, m.pixels);
}

TEST(FrameWarp, PinholeCropAndScaleMovesPixels) {
  // The undistorted camera is the original shifted by (5, 3) px and cropped.
  const Camera orig = Make(CameraModelId::kPinhole, 40, 30, {50, 50, 20, 15});
  const Camera und = Make(CameraModelId::kPinhole, 30, 24, {50, 50, 15, 12});
  const FrameWarp warp(orig, und);
  EXPECT_FALSE(warp.identity());
  MaskImage m(40, 30);
  m.at(10, 8) = 255;
  const MaskImage out = warp.Apply(m);
  ASSERT_EQ(out.width, 30);
  ASSERT_EQ(out.height, 24);
  EXPECT_EQ(out.at(5, 5), 255);
  EXPECT_EQ(MaskArea(out), 1u);
}

TEST(FrameWarp, DistortedToUndistortedFollowsTheCameraModels) {
  const Camera orig = Make(CameraModelId::kOpenCV, 80, 60, {60, 58, 40, 30, 0.2, -0.05, 0.001, 0.002});
  const Camera und = Make(CameraModelId::kPinhole, 76, 56, {60, 58, 38, 28});
  const FrameWarp warp(orig, und);
  // Mark a disc around an original-frame point; its undistorted image must
  // land where the pinhole projection of the same ray is.
  const Eigen::Vector2d ray(0.4, -0.3);
  const Eigen::Vector2d p_orig = orig.ImgFromCam(ray);
  const Eigen::Vector2d p_und = und.ImgFromCam(ray);
  MaskImage m(80, 60);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x)
      if ((Eigen::Vector2d(x + 0.5, y + 0.5) - p_orig).norm() < 4.0) m.at(x, y) = 255;
  const MaskImage out = warp.Apply(m);
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      if (out.at(x, y) == 255) sx += x + 0.5, sy += y + 0.5, ++n;
  ASSERT_GT(n, 20);
  EXPECT_NEAR(sx / n, p_und.x(), 0.8);
  EXPECT_NEAR(sy / n, p_und.y(), 0.8);
  // Values are copied, never blended.
  for (uint8_t v : out.pixels) EXPECT_TRUE(v == 0 || v == 255);
}

TEST(FrameWarp, PixelsOutsideTheOriginalAreZero) {
  const Camera orig = Make(CameraModelId::kPinhole, 20, 20, {20, 20, 10, 10});
  const Camera und = Make(CameraModelId::kPinhole, 40, 40, {20, 20, 20, 20});  // wider than the original
  MaskImage full(20, 20, 255);
  const MaskImage out = FrameWarp(orig, und).Apply(full);
  EXPECT_EQ(out.at(0, 0), 0);
  EXPECT_EQ(out.at(20, 20), 255);
  EXPECT_EQ(MaskArea(out), 400u);
}

TEST(ResizeNearest, PicksTheSourcePixelOfEachCentre) {
  MaskImage m(2, 2);
  m.at(1, 0) = 255;
  const MaskImage up = ResizeNearest(m, 4, 4);
  EXPECT_EQ(up.at(2, 0), 255);
  EXPECT_EQ(up.at(3, 1), 255);
  EXPECT_EQ(up.at(1, 0), 0);
  EXPECT_EQ(MaskArea(up), 4u);
  EXPECT_EQ(ResizeNearest(up, 2, 2).pixels, m.pixels);
}

}  // namespace
}  // namespace carf::masks
