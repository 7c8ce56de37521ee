#include "carf/fitting/training_views.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/image_io.h"

namespace carf::fitting {

ViewImage LoadViewImage(const fs::path& path, int width, int height) {
  cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) ThrowInput("{}: cannot read or decode the image", path.string());
  if (bgr.cols != width || bgr.rows != height) {
    cv::Mat resized;
    const bool shrink = width < bgr.cols;
    cv::resize(bgr, resized, cv::Size(width, height), 0, 0, shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
    bgr = resized;
  }
  ViewImage out;
  out.width = width;
  out.height = height;
  const size_t plane = static_cast<size_t>(width) * height;
  out.rgb.resize(3 * plane);
  for (int y = 0; y < height; ++y) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < width; ++x) {
      const size_t p = static_cast<size_t>(y) * width + x;
      for (int c = 0; c < 3; ++c) out.rgb[c * plane + p] = row[x][2 - c] / 255.0f;
    }
  }
  return out;
}

ViewSet ViewSet::Load(const fs::path& images_dir, const fs::path& model_dir, const ViewLoadOptions& options) {
  if (options.downscale < 1.0 || !std::isfinite(options.downscale)) {
    ThrowInput("image downscale must be >= 1 (got {})", options.downscale);
  }
  if (options.test_every < 0) ThrowInput("test_every must be >= 0 (got {})", options.test_every);
  if (options.max_side < 0) ThrowInput("max_side must be >= 0 (got {})", options.max_side);
  if (options.max_cached_images < 1) ThrowInput("the image cache must hold at least one image");
  if (!colmap::IsModelDirectory(model_dir)) {
    ThrowInput("{}: no sparse model (cameras, images, points3D); run carf_sfm first", model_dir.string());
  }
  if (!fs::is_directory(images_dir)) ThrowInput("{}: image folder missing", images_dir.string());
  ViewSet set;
  set.options_ = options;
  set.model_ = std::make_shared<colmap::Reconstruction>(colmap::ReadReconstruction(model_dir));
  const colmap::Reconstruction& rec = *set.model_;
  if (rec.images.empty()) ThrowInput("{}: the sparse model has no registered image", model_dir.string());
  std::vector<const colmap::Image*> images;
  for (const auto& [id, image] : rec.images) images.push_back(&image);
  std::sort(images.begin(), images.end(),
            [](const colmap::Image* a, const colmap::Image* b) { return a->name < b->name; });
  for (size_t i = 0; i < images.size(); ++i) {
    const colmap::Image& image = *images[i];
    const auto cam_it = rec.cameras.find(image.camera_id);
    if (cam_it == rec.cameras.end()) ThrowInput("image {}: camera {} missing", image.name, image.camera_id);
    const colmap::Camera& camera = cam_it->second;
    TrainingView view;
    view.name = image.name;
    view.image_path = images_dir / image.name;
    view.is_test = options.use_test_views
                       ? std::find(options.test_views.begin(), options.test_views.end(), image.name) !=
                             options.test_views.end()
                       : options.test_every > 0 && i % static_cast<size_t>(options.test_every) == 0;
    if (!fs::is_regular_file(view.image_path)) {
      ThrowInput("image {} of the model is missing on disk ({})", image.name, view.image_path.string());
    }
    const ImageFileInfo info = ProbeImage(view.image_path);
    if (static_cast<uint64_t>(info.width) != camera.width || static_cast<uint64_t>(info.height) != camera.height) {
      ThrowInput("image {} is {}x{} but its camera {} is {}x{}", image.name, info.width, info.height,
                 image.camera_id, camera.width, camera.height);
    }
    view.source_width = info.width;
    view.source_height = info.height;
    splat::RasterCamera rc = splat::RasterCameraFromColmap(camera, image);  // InputError unless pinhole
    double scale = 1.0 / options.downscale;
    const double longest = std::max(info.width, info.height) * scale;
    if (options.max_side > 0 && longest > options.max_side) scale *= options.max_side / longest;
    const int w = std::max(1, static_cast<int>(std::lround(info.width * scale)));
    const int h = std::max(1, static_cast<int>(std::lround(info.height * scale)));
    const double sx = static_cast<double>(w) / info.width, sy = static_cast<double>(h) / info.height;
    rc.width = w;
    rc.height = h;
    rc.fx *= sx;
    rc.cx *= sx;
    rc.fy *= sy;
    rc.cy *= sy;
    view.camera = rc;
    view.center = image.ProjectionCenter();
    set.views_.push_back(std::move(view));
  }
  return set;
}

std::vector<size_t> ViewSet::TrainIndices() const {
  std::vector<size_t> out;
  for (size_t i = 0; i < views_.size(); ++i) {
    if (!views_[i].is_test) out.push_back(i);
  }
  return out;
}

std::vector<size_t> ViewSet::TestIndices() const {
  std::vector<size_t> out;
  for (size_t i = 0; i < views_.size(); ++i) {
    if (views_[i].is_test) out.push_back(i);
  }
  return out;
}

std::shared_ptr<const ViewImage> ViewSet::Image(size_t i) const {
  CARF_ASSERT(i < views_.size());
  Cache& cache = *cache_;
  {
    std::lock_guard<std::mutex> lock(cache.mutex);
    const auto it = cache.entries.find(i);
    if (it != cache.entries.end()) {
      cache.lru.splice(cache.lru.begin(), cache.lru, it->second.second);
      return it->second.first;
    }
  }
  const TrainingView& v = views_[i];
  auto image = std::make_shared<const ViewImage>(LoadViewImage(v.image_path, v.camera.width, v.camera.height));
  std::lock_guard<std::mutex> lock(cache.mutex);
  const auto it = cache.entries.find(i);
  if (it != cache.entries.end()) return it->second.first;
  cache.lru.push_front(i);
  cache.entries.emplace(i, std::make_pair(image, cache.lru.begin()));
  while (cache.entries.size() > options_.max_cached_images) {
    cache.entries.erase(cache.lru.back());
    cache.lru.pop_back();
  }
  return image;
}

size_t ViewSet::num_cached() const {
  std::lock_guard<std::mutex> lock(cache_->mutex);
  return cache_->entries.size();
}

double ViewSet::SceneExtent() const {
  std::vector<Eigen::Vector3d> centers;
  for (const TrainingView& v : views_) {
    if (!v.is_test) centers.push_back(v.center);
  }
  if (centers.empty()) return 1.0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& c : centers) mean += c;
  mean /= static_cast<double>(centers.size());
  double diagonal = 0;
  for (const auto& c : centers) diagonal = std::max(diagonal, (c - mean).norm());
  const double extent = diagonal * 1.1;
  return extent > 1e-9 ? extent : 1.0;
}

void DownsampleView(const splat::RasterCamera& camera, const ViewImage& image, int level,
                    splat::RasterCamera* out_camera, ViewImage* out_image) {
  CARF_ASSERT(level >= 0 && image.width == camera.width && image.height == camera.height);
  const int f = 1 << level;
  const int w = std::max(1, image.width / f), h = std::max(1, image.height / f);
  const int fx = std::min(f, image.width), fy = std::min(f, image.height);  // block size (tiny images)
  *out_camera = camera;
  out_camera->width = w;
  out_camera->height = h;
  out_camera->fx = camera.fx / f;
  out_camera->fy = camera.fy / f;
  out_camera->cx = camera.cx / f;
  out_camera->cy = camera.cy / f;
  out_image->width = w;
  out_image->height = h;
  out_image->rgb.assign(static_cast<size_t>(3) * w * h, 0.0f);
  const float norm = 1.0f / static_cast<float>(fx * fy);
  const size_t in_plane = static_cast<size_t>(image.width) * image.height, out_plane = static_cast<size_t>(w) * h;
  for (int c = 0; c < 3; ++c) {
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        float sum = 0.0f;
        for (int dy = 0; dy < fy; ++dy) {
          const float* row = image.rgb.data() + c * in_plane + static_cast<size_t>(y * fy + dy) * image.width + x * fx;
          for (int dx = 0; dx < fx; ++dx) sum += row[dx];
        }
        out_image->rgb[c * out_plane + static_cast<size_t>(y) * w + x] = sum * norm;
      }
    }
  }
}

}  // namespace carf::fitting
