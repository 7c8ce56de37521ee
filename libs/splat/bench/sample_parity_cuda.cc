// The rasterizer's CPU / CUDA parity on a real scene (scripts/gpu_check.sh
// runs it on the sample's pretrained Gaussians when gpu_bundle/ carries
// them): for a few of the workspace's training cameras, RGB (SH) with the
// full backward and one feature channel with the channel-only backward, on
// both devices through the host API; prints the forward's largest absolute
// error and each gradient's error relative to its largest entry against the
// bounds of the GPU check (1e-4 and 1e-3), and exits 1 when one is exceeded.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench_scene.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/splat/device_raster.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"

namespace {

using namespace carf;
using namespace carf::splat;

double MaxAbs(const std::vector<float>& v) {
  double m = 0;
  for (float x : v) m = std::max(m, std::abs(static_cast<double>(x)));
  return m;
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

double Relative(const std::vector<float>& a, const std::vector<float>& ref) {
  const double s = MaxAbs(ref);
  return s > 0 ? MaxAbsDiff(a, ref) / s : MaxAbs(a);
}

struct Result {
  double forward = 0, gradient = 0;  // image max abs error; the worst gradient's relative error
  std::string worst;                 // which gradient
};

Result Compare(const RasterInputs<float>& in, const RasterCamera& cam, bool channel_only) {
  RasterOptions opt;
  opt.render_depth = false;
  opt.channel_grads_only = channel_only;
  RasterContext<float> cc, gc;
  RasterOutput<float> co, go;
  RasterizeForward(in, cam, opt, &cc, &co);
  opt.device = RasterDevice::kCuda;
  RasterizeForward(in, cam, opt, &gc, &go);
  Result r;
  r.forward = MaxAbsDiff(go.image, co.image);
  const std::vector<float> dimage = bench::PixelGradients(co.image.size());
  RasterOutputGrads<float> og;
  og.image = dimage.data();
  RasterGradients<float> cg, gg;
  opt.device = RasterDevice::kCpu;
  RasterizeBackward(in, cam, opt, og, &cc, &cg);
  opt.device = RasterDevice::kCuda;
  RasterizeBackward(in, cam, opt, og, &gc, &gg);
  auto consider = [&](const char* name, const std::vector<float>& g, const std::vector<float>& c) {
    if (c.empty()) return;
    const double e = Relative(g, c);
    if (e >= r.gradient) {
      r.gradient = e;
      r.worst = name;
    }
  };
  consider("sh", gg.sh, cg.sh);
  consider("features", gg.features, cg.features);
  if (!channel_only) {
    consider("means", gg.means, cg.means);
    consider("means2d", gg.means2d, cg.means2d);
    consider("log_scales", gg.log_scales, cg.log_scales);
    consider("rotations", gg.rotations, cg.rotations);
    consider("logit_opacities", gg.logit_opacities, cg.logit_opacities);
  }
  return r;
}

int Run(int argc, char** argv) {
  CLI::App app{"CPU / CUDA rasterizer parity on a workspace's Gaussians and cameras"};
  std::string workspace, json;
  int views = 3;
  app.add_option("--workspace", workspace, "Workspace (gaussians/point_cloud.ply, colmap/undistorted/sparse)")
      ->required();
  app.add_option("--views", views, "Cameras compared (spread over the model's)")->capture_default_str();
  app.add_option("--json", json, "Write results as JSON here");
  int exit_code = 0;
  if (!ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  if (!DeviceRasterAvailable()) ThrowInput("no usable CUDA device (or no CUDA backend in this build)");
  const GaussianSet g = ReadGaussiansPly(fs::path(workspace) / "gaussians" / "point_cloud.ply");
  const NamedCameras cams = WorkspaceCameras(workspace, {});
  if (cams.empty()) ThrowInput("{}: no cameras", workspace);
  std::vector<float> feature(g.size());
  for (size_t i = 0; i < g.size(); ++i) feature[i] = std::sin(0.37f * static_cast<float>(i));
  nlohmann::json rows = nlohmann::json::array();
  bool ok = true;
  const int count = std::min<int>(views, static_cast<int>(cams.size()));
  fmt::print("parity on {} ({} Gaussians): forward max abs error (bound 1e-4), worst gradient relative error (bound 1e-3)\n",
             workspace, g.size());
  for (int k = 0; k < count; ++k) {
    const auto& [name, cam] = cams[static_cast<size_t>(k) * cams.size() / static_cast<size_t>(count)];
    for (bool channel_only : {false, true}) {
      const Result r = channel_only ? Compare(FeatureInputs(g, feature.data(), 1), cam, true)
                                    : Compare(ShInputs(g), cam, false);
      const bool pass = r.forward < 1e-4 && r.gradient < 1e-3;
      ok &= pass;
      const char* what = channel_only ? "C=1 channel-only" : "RGB full";
      fmt::print("  {:<24} {}x{} {:<16}: forward {:.2e}, gradient {:.2e} ({}) {}\n", name, cam.width, cam.height, what,
                 r.forward, r.gradient, r.worst, pass ? "pass" : "FAIL");
      rows.push_back({{"view", name}, {"case", what}, {"forward_max_abs", r.forward}, {"gradient_relative", r.gradient},
                      {"worst", r.worst}, {"pass", pass}});
    }
  }
  if (!json.empty()) WriteFileAtomic(json, nlohmann::json{{"gaussians", g.size()}, {"rows", rows}}.dump(2) + "\n");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) { return carf::RunApp("carf_sample_parity_cuda", [&] { return Run(argc, argv); }); }
