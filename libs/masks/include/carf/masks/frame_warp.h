// Bringing a mask from the original image frame (the possibly distorted
// camera of colmap/sparse/0, the size of ws/images) into the undistorted
// frame training uses (the PINHOLE camera of colmap/undistorted/sparse).
//
// Nearest-neighbour through the camera models: for every undistorted pixel
// centre p = (x + 0.5, y + 0.5),
//   ray = undistorted.CamFromImg(p);  q = original.ImgFromCam(ray);
//   value = source pixel (floor(q.x), floor(q.y)), or 0 when outside.
// COLMAP's image_undistorter keeps the rays (same rotation), so this is the
// inverse of its resampling; values are copied, never blended, so binary
// masks stay binary.
#pragma once

#include <cstdint>
#include <vector>

#include "carf/colmap/camera.h"
#include "carf/masks/mask_image.h"

namespace carf::masks {

class FrameWarp {
 public:
  FrameWarp(const colmap::Camera& original, const colmap::Camera& undistorted);

  // True when both frames coincide pixel for pixel (same size and pinhole
  // intrinsics, no distortion): Apply() then returns the mask unchanged.
  bool identity() const { return identity_; }
  int src_width() const { return src_w_; }
  int src_height() const { return src_h_; }
  int dst_width() const { return dst_w_; }
  int dst_height() const { return dst_h_; }

  // `mask` must have the original camera's size.
  MaskImage Apply(const MaskImage& mask) const;

 private:
  int src_w_ = 0, src_h_ = 0, dst_w_ = 0, dst_h_ = 0;
  bool identity_ = false;
  // Per destination pixel (row-major): source index, or -1 when outside.
  std::vector<int64_t> source_index_;
};

}  // namespace carf::masks
