#include "carf/core/image_write.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"

namespace carf {

cv::Mat PlanarRgbToBgr(const float* rgb, int width, int height) {
  cv::Mat bgr(height, width, CV_8UC3, cv::Scalar(0, 0, 0));
  if (rgb == nullptr) return bgr;
  const size_t plane = static_cast<size_t>(width) * height;
  for (int y = 0; y < height; ++y) {
    cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < width; ++x) {
      const size_t p = static_cast<size_t>(y) * width + x;
      for (int c = 0; c < 3; ++c) {
        row[x][2 - c] = static_cast<uint8_t>(std::lround(std::clamp(rgb[c * plane + p], 0.0f, 1.0f) * 255.0f));
      }
    }
  }
  return bgr;
}

std::string EncodePng(const cv::Mat& image) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", image, png)) ThrowError("PNG encoding failed ({}x{}, type {})", image.cols, image.rows, image.type());
  return std::string(png.begin(), png.end());
}

void WritePngAtomic(const std::filesystem::path& path, const cv::Mat& image) {
  std::string png;
  try {
    png = EncodePng(image);
  } catch (const Error& e) {
    ThrowError("{}: {}", path.string(), e.what());
  }
  if (!path.parent_path().empty()) std::filesystem::create_directories(path.parent_path());
  WriteFileAtomic(path, png);
}

}  // namespace carf
