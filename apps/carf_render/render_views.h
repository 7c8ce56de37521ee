// What carf_render does, apart from flag parsing: render a PLY for a list of
// cameras and write the images (PNG) to a folder.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "carf/splat/gaussians.h"
#include "carf/splat/raster_camera.h"
#include "carf/splat/rasterizer.h"

namespace carf::render {

namespace fs = std::filesystem;

struct RenderViewsOptions {
  fs::path out_dir;
  std::vector<double> background = {0, 0, 0};  // RGB in [0, 1]
  splat::RasterDevice device = splat::RasterDevice::kCpu;
  bool write_depth = false;  // <name>.depth.png: 16-bit, mean depth (depth/alpha) in millimetres, 0 = empty
  bool write_alpha = false;  // <name>.alpha.png: 8-bit accumulated alpha
};

// Renders every camera and writes <out_dir>/<name>.png (+ depth/alpha);
// returns the number of images written.
int RenderViews(const splat::GaussianSet& gaussians, const splat::NamedCameras& cameras, const RenderViewsOptions& options);

}  // namespace carf::render
