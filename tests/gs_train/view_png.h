// A rendered view of a synthetic scene written as an 8-bit PNG, for the
// stage tests' workspaces. Apart from synthetic_scene.h because it brings in
// OpenCV, which the CUDA emulation's headers must not follow.
#pragma once

#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carf/core/image_write.h"
#include "carf/fitting/training_views.h"

namespace carf::gs_train::testing {

// Values clamped to [0, 1].
inline void WritePng(const std::filesystem::path& path, const fitting::ViewImage& img) {
  ASSERT_TRUE(cv::imwrite(path.string(), PlanarRgbToBgr(img.rgb.data(), img.width, img.height)));
}

}  // namespace carf::gs_train::testing
