#include "carf/refer/query_images.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/image_write.h"

namespace carf::refer {

cv::Mat MaskToMat(const masks::MaskImage& mask) {
  cv::Mat m(mask.height, mask.width, CV_8UC1);
  for (int y = 0; y < mask.height; ++y) std::copy_n(&mask.pixels[static_cast<size_t>(y) * mask.width], mask.width, m.ptr<uint8_t>(y));
  return m;
}

cv::Mat HeatMap(const LogitImage& image) {
  cv::Mat in(image.height, image.width, CV_8UC1);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const float m = image.logit[static_cast<size_t>(y) * image.width + x];
      in.at<uint8_t>(y, x) = static_cast<uint8_t>(std::lround(255.0 / (1.0 + std::exp(-m))));
    }
  }
  cv::Mat heat;
  cv::applyColorMap(in, heat, cv::COLORMAP_JET);
  return heat;
}

cv::Mat PhotoMat(const std::vector<float>& rgb, int width, int height) {
  return PlanarRgbToBgr(rgb.empty() ? nullptr : rgb.data(), width, height);
}

cv::Mat Overlay(const std::vector<float>& rgb, const masks::MaskImage& mask, std::array<float, 3> tint) {
  cv::Mat out = PhotoMat(rgb, mask.width, mask.height);
  for (int y = 0; y < mask.height; ++y) {
    for (int x = 0; x < mask.width; ++x) {
      if (mask.at(x, y) < masks::kMaskThreshold) continue;
      cv::Vec3b& px = out.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        const float value = 0.5f * (px[2 - c] / 255.0f) + 0.5f * tint[c];
        px[2 - c] = static_cast<uint8_t>(std::lround(std::clamp(value, 0.0f, 1.0f) * 255.0f));
      }
    }
  }
  return out;
}

splat::GaussianSet GaussianSubset(const splat::GaussianSet& gaussians, const std::vector<uint32_t>& keep) {
  splat::GaussianSet subset;
  subset.sh_degree = gaussians.sh_degree;
  subset.Resize(keep.size());
  const size_t k = static_cast<size_t>(gaussians.num_sh_coeffs()) * 3;
  for (size_t j = 0; j < keep.size(); ++j) {
    const size_t i = keep[j];
    std::copy_n(&gaussians.means[i * 3], 3, &subset.means[j * 3]);
    std::copy_n(&gaussians.log_scales[i * 3], 3, &subset.log_scales[j * 3]);
    std::copy_n(&gaussians.rotations[i * 4], 4, &subset.rotations[j * 4]);
    subset.logit_opacities[j] = gaussians.logit_opacities[i];
    std::copy_n(&gaussians.sh[i * k], k, &subset.sh[j * k]);
  }
  return subset;
}

}  // namespace carf::refer
