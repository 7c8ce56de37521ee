#include "carf/masks/frame_warp.h"

#include <cmath>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::masks {

FrameWarp::FrameWarp(const colmap::Camera& original, const colmap::Camera& undistorted)
    : src_w_(static_cast<int>(original.width)),
      src_h_(static_cast<int>(original.height)),
      dst_w_(static_cast<int>(undistorted.width)),
      dst_h_(static_cast<int>(undistorted.height)) {
  identity_ = original.IsUndistorted() && undistorted.IsUndistorted() && src_w_ == dst_w_ && src_h_ == dst_h_ &&
              original.FocalX() == undistorted.FocalX() && original.FocalY() == undistorted.FocalY() &&
              original.PrincipalX() == undistorted.PrincipalX() && original.PrincipalY() == undistorted.PrincipalY();
  if (identity_) return;
  source_index_.assign(static_cast<size_t>(dst_w_) * dst_h_, -1);
  // Rows run in parallel; each row writes only its own slice of the map.
  ThreadPool::Global().ParallelFor(0, dst_h_, [&](std::ptrdiff_t y) {
    for (int x = 0; x < dst_w_; ++x) {
      const Eigen::Vector2d ray = undistorted.CamFromImg(Eigen::Vector2d(x + 0.5, static_cast<double>(y) + 0.5));
      const Eigen::Vector2d q = original.ImgFromCam(ray);
      if (!std::isfinite(q.x()) || !std::isfinite(q.y())) continue;
      const double fx = std::floor(q.x()), fy = std::floor(q.y());
      if (fx < 0 || fy < 0 || fx >= src_w_ || fy >= src_h_) continue;
      source_index_[static_cast<size_t>(y) * dst_w_ + x] = static_cast<int64_t>(fy) * src_w_ + static_cast<int64_t>(fx);
    }
  });
}

MaskImage FrameWarp::Apply(const MaskImage& mask) const {
  CARF_ASSERT(mask.width == src_w_ && mask.height == src_h_);
  if (identity_) return mask;
  MaskImage out(dst_w_, dst_h_);
  for (size_t i = 0; i < source_index_.size(); ++i) {
    const int64_t s = source_index_[i];
    if (s >= 0) out.pixels[i] = mask.pixels[static_cast<size_t>(s)];
  }
  return out;
}

}  // namespace carf::masks
