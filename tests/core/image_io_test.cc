#include "carf/core/image_io.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <fstream>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/image_write.h"
#include "testing/test_util.h"

namespace carf {
namespace {

void WritePng(const fs::path& p, int w, int h) {
  cv::Mat m(h, w, CV_8UC3, cv::Scalar(10, 20, 30));
  ASSERT_TRUE(cv::imwrite(p.string(), m));
}

TEST(ImageIo, ProbeReportsSize) {
  testing::TempDir tmp;
  WritePng(tmp / "a.png", 17, 9);
  const auto info = ProbeImage(tmp / "a.png");
  EXPECT_EQ(info.width, 17);
  EXPECT_EQ(info.height, 9);
  EXPECT_EQ(info.channels, 3);
}

TEST(ImageIo, CorruptAndTruncatedImagesAreInputErrorsNamingTheFile) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp / "garbage.jpg", "definitely not a jpeg");
  WritePng(tmp / "full.png", 64, 64);
  const std::string bytes = ReadFile(tmp / "full.png");
  WriteFileAtomic(tmp / "cut.png", bytes.substr(0, bytes.size() / 3));
  for (const char* name : {"garbage.jpg", "cut.png"}) {
    try {
      ProbeImage(tmp / name);
      FAIL() << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

TEST(ImageIo, ValidateFolderRejectsMissingEmptyAndTooFew) {
  testing::TempDir tmp;
  EXPECT_THROW(ValidateImageFolder(tmp / "missing", 2), InputError);
  fs::create_directories(tmp / "empty");
  EXPECT_THROW(ValidateImageFolder(tmp / "empty", 2), InputError);
  fs::create_directories(tmp / "one");
  WritePng(tmp / "one" / "a.png", 8, 8);
  EXPECT_THROW(ValidateImageFolder(tmp / "one", 2), InputError);
  WritePng(tmp / "one" / "b.png", 8, 8);
  EXPECT_EQ(ValidateImageFolder(tmp / "one", 2).size(), 2u);
}

}  // namespace
}  // namespace carf

namespace carf {
namespace {

// Planar RGB in [0, 1] to 8-bit BGR: channel order swapped, values clamped
// and rounded; the PNG decodes back to the same pixels; the writer makes its
// folders and names the file it cannot write.
TEST(ImageWriteTest, PlanarRgbBecomesBgrAndRoundTripsThroughPng) {
  const int w = 3, h = 2;
  std::vector<float> rgb(3 * w * h, 0.0f);
  auto at = [&](int c, int x, int y) -> float& { return rgb[static_cast<size_t>(c * w * h + y * w + x)]; };
  at(0, 0, 0) = 1.0f;    // red
  at(1, 1, 0) = 0.5f;    // half green: 127.5 rounds to 128
  at(2, 2, 1) = 7.0f;    // blue beyond 1: clamped
  at(0, 1, 1) = -3.0f;   // below 0: clamped
  const cv::Mat bgr = PlanarRgbToBgr(rgb.data(), w, h);
  ASSERT_EQ(bgr.type(), CV_8UC3);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 1), cv::Vec3b(0, 128, 0));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 2), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(cv::countNonZero(PlanarRgbToBgr(nullptr, w, h).reshape(1)), 0);
  const std::string png = EncodePng(bgr);
  const cv::Mat back = cv::imdecode(std::vector<uchar>(png.begin(), png.end()), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(back, bgr, cv::NORM_INF), 0.0);
  carf::testing::TempDir dir;
  WritePngAtomic(dir / "a" / "b" / "x.png", bgr);
  EXPECT_EQ(cv::norm(cv::imread((dir / "a" / "b" / "x.png").string(), cv::IMREAD_UNCHANGED), bgr, cv::NORM_INF), 0.0);
  std::ofstream(dir / "file") << "not a folder";
  try {
    WritePngAtomic(dir / "file" / "x.png", bgr);
    ADD_FAILURE() << "wrote below a file";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("file"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace carf
