// Image files: probing (decode check + size) and validated image folders.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace carf {

namespace fs = std::filesystem;

struct ImageFileInfo {
  fs::path relative_path;  // relative to the folder it was listed from
  int width = 0;
  int height = 0;
  int channels = 0;
};

// Decodes `path` and returns its size; throws InputError naming the file when
// it cannot be read or decoded (corrupt, truncated, unsupported format).
ImageFileInfo ProbeImage(const fs::path& path);

// Lists and decodes every image under `dir` (in parallel). Throws InputError
// when the folder is missing, holds fewer than `min_images` images, or holds a
// file that does not decode.
std::vector<ImageFileInfo> ValidateImageFolder(const fs::path& dir, int min_images);

}  // namespace carf
