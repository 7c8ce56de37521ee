// The views a pretraining run fits: the undistorted COLMAP model of a
// workspace (ws/colmap/undistorted/{images,sparse}), split into training and
// held-out test views, with images decoded lazily into a bounded cache.
//
// Split: images sorted by name; index i is a test view when
// test_every > 0 and i % test_every == 0 (the reference's "llffhold" rule).
// Resolution: each image is resized by 1 / downscale, then further so that its
// longer side is at most max_side (0 = no limit); the camera's intrinsics are
// scaled by the same per-axis factors.
#pragma once

#include <cstddef>
#include <filesystem>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "carf/colmap/reconstruction.h"
#include "carf/splat/raster_camera.h"

namespace carf::fitting {

namespace fs = std::filesystem;

struct ViewLoadOptions {
  int test_every = 8;          // every n-th image (sorted by name) is held out; 0 = none
  // When set, exactly these image names are held out (test_every is then
  // ignored): the workspace's recorded split (core/test_split.h).
  bool use_test_views = false;
  std::vector<std::string> test_views;
  double downscale = 1.0;      // >= 1: divide the image size by this
  int max_side = 1600;         // longest side after scaling; 0 = no limit (the reference caps at 1600)
  size_t max_cached_images = 64;  // decoded images kept in memory (LRU)
};

struct TrainingView {
  std::string name;       // image name in the model
  fs::path image_path;    // file on disk
  bool is_test = false;
  int source_width = 0, source_height = 0;  // size on disk (= the camera's)
  splat::RasterCamera camera;               // at the training resolution
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // camera centre in world coordinates
};

// A decoded image: planar RGB floats in [0, 1], 3 x H x W.
struct ViewImage {
  int width = 0, height = 0;
  std::vector<float> rgb;
};

// The view at 1 / 2^level of its resolution, for coarse-to-fine training:
// each output pixel averages a 2^level x 2^level block (a trailing partial
// row or column is dropped), and the intrinsics are divided by 2^level, which
// is exact in COLMAP's pixel frame (pixel centres at +0.5). level 0 copies.
void DownsampleView(const splat::RasterCamera& camera, const ViewImage& image, int level,
                    splat::RasterCamera* out_camera, ViewImage* out_image);

class ViewSet {
 public:
  // Reads the model and checks every image (exists, decodes, size equals the
  // camera's): InputError naming the first problem. Model cameras must be
  // PINHOLE or SIMPLE_PINHOLE.
  static ViewSet Load(const fs::path& images_dir, const fs::path& model_dir, const ViewLoadOptions& options);

  const std::vector<TrainingView>& views() const { return views_; }
  std::vector<size_t> TrainIndices() const;
  std::vector<size_t> TestIndices() const;
  const colmap::Reconstruction& model() const { return *model_; }

  // The decoded, resized image of view i (cached; thread-safe). Throws
  // InputError when the file no longer decodes.
  std::shared_ptr<const ViewImage> Image(size_t i) const;
  size_t num_cached() const;

  // The reference's "cameras_extent": 1.1 x the largest distance of a
  // training camera centre from their mean (1 when degenerate).
  double SceneExtent() const;

 private:
  ViewLoadOptions options_;
  std::shared_ptr<colmap::Reconstruction> model_;
  std::vector<TrainingView> views_;
  struct Cache {
    std::mutex mutex;
    std::list<size_t> lru;  // front = most recent
    std::unordered_map<size_t, std::pair<std::shared_ptr<const ViewImage>, std::list<size_t>::iterator>> entries;
  };
  std::unique_ptr<Cache> cache_ = std::make_unique<Cache>();
};

// Loads an image file as planar RGB in [0, 1] resized to width x height (area
// interpolation when shrinking).
ViewImage LoadViewImage(const fs::path& path, int width, int height);

}  // namespace carf::fitting
