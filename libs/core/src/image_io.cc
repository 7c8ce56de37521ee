#include "carf/core/image_io.h"

#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/thread_pool.h"

namespace carf {

ImageFileInfo ProbeImage(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) ThrowInput("image {} does not exist", path.string());
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty()) ThrowInput("cannot decode image {} (corrupt or unsupported format)", path.string());
  ImageFileInfo info;
  info.relative_path = path.filename();
  info.width = image.cols;
  info.height = image.rows;
  info.channels = image.channels();
  return info;
}

std::vector<ImageFileInfo> ValidateImageFolder(const fs::path& dir, int min_images) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) ThrowInput("image folder {} does not exist", dir.string());
  if (!fs::is_directory(dir, ec)) ThrowInput("{} is not a folder", dir.string());
  const std::vector<fs::path> files = ListImageFiles(dir);
  if (files.empty()) ThrowInput("image folder {} holds no images (jpg, png, tif, bmp)", dir.string());
  if (static_cast<int>(files.size()) < min_images) {
    ThrowInput("image folder {} holds {} image{}; at least {} are needed", dir.string(), files.size(),
               files.size() == 1 ? "" : "s", min_images);
  }
  std::vector<ImageFileInfo> infos(files.size());
  ThreadPool::Global().ParallelFor(0, static_cast<std::ptrdiff_t>(files.size()), [&](std::ptrdiff_t i) {
    infos[i] = ProbeImage(dir / files[i]);
    infos[i].relative_path = files[i];
  });
  return infos;
}

}  // namespace carf
