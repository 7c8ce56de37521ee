#include "carf/core/image_io.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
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
