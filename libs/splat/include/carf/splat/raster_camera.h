// The camera a rasterizer call renders from: an undistorted pinhole camera
// with COLMAP's conventions (+Z forward, +Y down, the centre of the first pixel
// at (0.5, 0.5)) and a world-to-camera pose.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace carf::colmap {
struct Camera;
struct Image;
}  // namespace carf::colmap

namespace carf::splat {

struct RasterCamera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels; (cx, cy) as COLMAP (centres at +0.5)
  // x_cam = cam_from_world_rotation * x_world + cam_from_world_translation (row-major).
  std::array<double, 9> cam_from_world_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::array<double, 3> cam_from_world_translation{0, 0, 0};

  // Throws InputError unless the size and focal lengths are positive and finite.
  void Check() const;
};

// From a COLMAP camera (SIMPLE_PINHOLE or PINHOLE; other models are
// InputError: render from the undistorted model) and its registered image.
RasterCamera RasterCameraFromColmap(const colmap::Camera& camera, const colmap::Image& image);

// (image name without extension, camera) pairs.
using NamedCameras = std::vector<std::pair<std::string, RasterCamera>>;

// The workspace's undistorted cameras (ws/colmap/undistorted/sparse[/0]) in
// image-name order, restricted to `views` (image names, in that order) when
// not empty; InputError for unknown names or a missing model.
NamedCameras WorkspaceCameras(const std::filesystem::path& workspace, const std::vector<std::string>& views);

}  // namespace carf::splat
