#include "carf/masks/mask_io.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf::masks {
namespace {

using carf::testing::TempDir;

TEST(MaskIo, PngRoundTripKeepsSoftValues) {
  TempDir tmp;
  MaskImage m(5, 3);
  m.at(1, 1) = 255;
  m.at(2, 1) = 77;
  WriteMaskPng(m, tmp / "m.png");
  const LoadedMask back = ReadMaskFile(tmp / "m.png");
  EXPECT_EQ(back.mask.pixels, m.pixels);
  EXPECT_FALSE(back.thresholded);
}

TEST(MaskIo, ZeroOneMasksAreScaled) {
  TempDir tmp;
  cv::Mat m = cv::Mat::zeros(4, 4, CV_8UC1);
  m.at<uint8_t>(1, 2) = 1;
  cv::imwrite((tmp / "b.png").string(), m);
  const LoadedMask back = ReadMaskFile(tmp / "b.png");
  EXPECT_EQ(back.mask.at(2, 1), 255);
  EXPECT_EQ(MaskArea(back.mask), 1u);
  // Colour masks: any coloured pixel.
  cv::Mat c = cv::Mat::zeros(4, 4, CV_8UC3);
  c.at<cv::Vec3b>(3, 0) = {0, 255, 0};
  cv::imwrite((tmp / "c.png").string(), c);
  EXPECT_EQ(ReadMaskFile(tmp / "c.png").mask.at(0, 3), 255);
}

TEST(MaskIo, JpegArtefactsAreThresholded) {
  TempDir tmp;
  cv::Mat m = cv::Mat::zeros(32, 32, CV_8UC1);
  cv::rectangle(m, {5, 5}, {20, 25}, cv::Scalar(255), cv::FILLED);
  cv::imwrite((tmp / "j.jpg").string(), m, {cv::IMWRITE_JPEG_QUALITY, 50});
  const LoadedMask back = ReadMaskFile(tmp / "j.jpg");
  EXPECT_TRUE(back.thresholded);
  for (uint8_t v : back.mask.pixels) EXPECT_TRUE(v == 0 || v == 255);
  EXPECT_EQ(back.mask.at(10, 10), 255);
  EXPECT_EQ(back.mask.at(28, 28), 0);
}

TEST(MaskIo, CorruptFilesAreInputErrorsNamingTheFile) {
  TempDir tmp;
  WriteFileAtomic(tmp / "bad.png", "not a png at all");
  try {
    ReadMaskFile(tmp / "bad.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find((tmp / "bad.png").string()), std::string::npos);
  }
  // Truncated PNG.
  MaskImage m(64, 64, 255);
  WriteMaskPng(m, tmp / "full.png");
  const std::string bytes = ReadFile(tmp / "full.png");
  WriteFileAtomic(tmp / "trunc.png", bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(ReadMaskFile(tmp / "trunc.png"), InputError);
  EXPECT_THROW(ReadMaskFile(tmp / "missing.png"), InputError);
  WriteFileAtomic(tmp / "empty.png", "");
  EXPECT_THROW(ReadMaskFile(tmp / "empty.png"), InputError);
}

}  // namespace
}  // namespace carf::masks
