#include "render_views.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/image_write.h"
#include "carf/core/log.h"
#include "carf/splat/rasterizer.h"

namespace carf::render {

int RenderViews(const splat::GaussianSet& gaussians, const splat::NamedCameras& cameras, const RenderViewsOptions& options) {
  const splat::RasterInputs<float> inputs = splat::ShInputs(gaussians);
  splat::RasterOptions raster;
  raster.background = options.background;
  raster.device = options.device;
  splat::RasterContext<float> ctx;  // reused across views
  splat::RasterOutput<float> out;
  int written = 0;
  for (const auto& [name, camera] : cameras) {
    splat::RasterizeForward(inputs, camera, raster, &ctx, &out);
    const int W = out.width, H = out.height;
    const size_t plane = static_cast<size_t>(W) * H;
    WritePngAtomic(options.out_dir / (name + ".png"), PlanarRgbToBgr(out.image.data(), W, H));
    if (options.write_alpha) {
      cv::Mat a(H, W, CV_8UC1);
      for (size_t p = 0; p < plane; ++p)
        a.data[p] = static_cast<uchar>(std::lround(std::clamp(out.alpha[p], 0.0f, 1.0f) * 255.0f));
      WritePngAtomic(options.out_dir / (name + ".alpha.png"), a);
    }
    if (options.write_depth) {
      cv::Mat d(H, W, CV_16UC1);
      for (size_t p = 0; p < plane; ++p) {
        const float a = out.alpha[p];
        const double mm = a > 1e-3f ? 1000.0 * out.depth[p] / a : 0.0;
        reinterpret_cast<uint16_t*>(d.data)[p] = static_cast<uint16_t>(std::clamp(std::lround(mm), 0L, 65535L));
      }
      WritePngAtomic(options.out_dir / (name + ".depth.png"), d);
    }
    ++written;
    log::Info("rendered {} ({}x{})", name, W, H);
  }
  return written;
}

}  // namespace carf::render
