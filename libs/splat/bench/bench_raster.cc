// Benchmark of the CPU rasterizer (scripts/bench_raster.sh runs it): forward
// and forward+backward times on seeded scenes, and the naive per-pixel
// reference of the tests on the smallest case, side by side in one run.
//
// Scene (the benchmark scene of docs/splat.md): means uniform in a box in front of the camera, scales such
// that the median Gaussian's 1-sigma ellipse covers about 30 px^2 at 512x512
// (the same world scene is rendered at every size), opacities uniform in
// 0.05..0.95, SH degree 3 for RGB, one feature channel for C = 1.
//
// With --ply P --workspace WS it times a trained model instead: forward and
// forward+backward (RGB from SH, a fixed pseudo-random dL/dpixel) over every
// undistorted camera of the workspace, per view and round (a fixed scene,
// unlike a training run's timings, which densification makes differ from
// build to build).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/thread_pool.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"
#include "bench_scene.h"
#include "reference_rasterizer.h"

namespace {

using namespace carf::splat;
using bench::BenchCamera;
using bench::BenchScene;
using bench::Median;
using bench::PixelGradients;

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::stoi(item));
  return v;
}

using Clock = std::chrono::steady_clock;

double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

struct Result {
  int gaussians = 0, size = 0, channels = 0, runs = 0;
  double forward_ms = 0, forward_backward_ms = 0;
  size_t visible = 0, tile_pairs = 0;
};

Result Measure(const GaussianSet& g, int size, int C, int runs) {
  const RasterCamera cam = BenchCamera(size);
  const RasterInputs<float> in = C == 3 ? ShInputs(g) : ExtraInputs(g);
  RasterOptions opt;
  if (C == 3) opt.background = {0, 0, 0};
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterGradients<float> grads;
  const std::vector<float> dimage = PixelGradients(static_cast<size_t>(C) * size * size);
  std::vector<double> fwd, both;
  for (int r = 0; r <= runs; ++r) {  // run 0 warms up the buffers
    const auto t0 = Clock::now();
    RasterizeForward(in, cam, opt, &ctx, &out);
    const auto t1 = Clock::now();
    RasterizeBackward(in, cam, opt, {dimage.data(), nullptr, nullptr}, &ctx, &grads);
    const auto t2 = Clock::now();
    if (r > 0) {
      fwd.push_back(ms(t0, t1));
      both.push_back(ms(t0, t2));
    }
  }
  Result res;
  res.gaussians = static_cast<int>(g.size());
  res.size = size;
  res.channels = C;
  res.runs = runs;
  res.forward_ms = Median(fwd);
  res.forward_backward_ms = Median(both);
  res.visible = std::count_if(out.radii.begin(), out.radii.end(), [](int r) { return r > 0; });
  res.tile_pairs = ctx.tile_lists.size();
  return res;
}

// Frozen geometry (the referring stage): per-Gaussian channel values are the
// only trainable inputs. Times the full forward + channel-only backward, and
// the captured weights' sparse render and render + backward.
struct FrozenResult {
  double channel_only_ms = 0, capture_ms = 0, weights_render_ms = 0, weights_both_ms = 0;
  size_t entries = 0, bytes = 0;
};

FrozenResult MeasureFrozen(const GaussianSet& g, int size, int runs) {
  const RasterCamera cam = BenchCamera(size);
  const RasterInputs<float> in = ExtraInputs(g);
  RasterOptions opt;
  opt.channel_grads_only = true;
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterGradients<float> grads;
  const std::vector<float> dimage = PixelGradients(static_cast<size_t>(size) * size);
  std::vector<double> both, capture, render, render_both;
  CompositingWeights w;
  WeightsBackwardScratch scratch;
  std::vector<float> image, dvalues;
  for (int r = 0; r <= runs; ++r) {
    const auto t0 = Clock::now();
    RasterizeForward(in, cam, opt, &ctx, &out);
    RasterizeBackward(in, cam, opt, {dimage.data(), nullptr, nullptr}, &ctx, &grads);
    const auto t1 = Clock::now();
    CaptureCompositingWeights(ctx, &w);
    const auto t2 = Clock::now();
    RenderWithWeights(w, g.extra.data(), 1, &image);
    const auto t3 = Clock::now();
    RenderWithWeightsBackward(w, dimage.data(), 1, &dvalues, &scratch);
    const auto t4 = Clock::now();
    if (r > 0) {
      both.push_back(ms(t0, t1));
      capture.push_back(ms(t1, t2));
      render.push_back(ms(t2, t3));
      render_both.push_back(ms(t2, t4));
    }
  }
  FrozenResult res;
  res.channel_only_ms = Median(both);
  res.capture_ms = Median(capture);
  res.weights_render_ms = Median(render);
  res.weights_both_ms = Median(render_both);
  res.entries = w.num_entries();
  res.bytes = w.bytes();
  return res;
}

// A trained model over a workspace's cameras: per round the mean over the
// views of the forward and the forward+backward times; medians and minima
// over the rounds (round 0 warms up). As in a training step: colour only
// (no depth output), a loss on the image alone.
struct PlyResult {
  size_t gaussians = 0, views = 0;
  int width = 0, height = 0, runs = 0;
  double forward_ms = 0, forward_backward_ms = 0, min_forward_ms = 0, min_forward_backward_ms = 0;
};

PlyResult MeasurePly(const GaussianSet& g, const NamedCameras& cameras, int runs) {
  const RasterInputs<float> in = ShInputs(g);
  RasterOptions opt;
  opt.background = {0, 0, 0};
  opt.render_depth = false;
  RasterContext<float> ctx;
  RasterOutput<float> out;
  RasterGradients<float> grads;
  std::vector<float> dimage;
  std::vector<double> fwd, both;
  for (int r = 0; r <= runs; ++r) {
    double f = 0, fb = 0;
    for (const auto& [name, cam] : cameras) {
      const size_t n = static_cast<size_t>(3) * cam.width * cam.height;
      if (dimage.size() != n) dimage = PixelGradients(n);
      const auto t0 = Clock::now();
      RasterizeForward(in, cam, opt, &ctx, &out);
      const auto t1 = Clock::now();
      RasterizeBackward(in, cam, opt, {dimage.data(), nullptr, nullptr}, &ctx, &grads);
      const auto t2 = Clock::now();
      f += ms(t0, t1);
      fb += ms(t0, t2);
    }
    if (r > 0) {
      fwd.push_back(f / cameras.size());
      both.push_back(fb / cameras.size());
    }
  }
  PlyResult res;
  res.gaussians = g.size();
  res.views = cameras.size();
  res.width = cameras.front().second.width;
  res.height = cameras.front().second.height;
  res.runs = runs;
  res.forward_ms = Median(fwd);
  res.forward_backward_ms = Median(both);
  res.min_forward_ms = *std::min_element(fwd.begin(), fwd.end());
  res.min_forward_backward_ms = *std::min_element(both.begin(), both.end());
  return res;
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_bench_raster", [&]() -> int {
    CLI::App app{"Benchmark of the CPU Gaussian rasterizer", "carf_bench_raster"};
    std::string gaussians = "10000,100000,1000000", sizes = "256,512,1024", channels = "1,3", json;
    int runs = 5;
    bool skip_slow = false, reference = true, main_only = false;
    app.add_option("--gaussians", gaussians, "Comma-separated scene sizes")->capture_default_str();
    app.add_option("--sizes", sizes, "Comma-separated square image sizes")->capture_default_str();
    app.add_option("--channels", channels, "Comma-separated channel counts (3 = RGB from SH)")->capture_default_str();
    app.add_option("--runs", runs, "Timed runs per case (median reported)")->capture_default_str();
    app.add_flag("--skip-slow", skip_slow, "Skip 1M Gaussians at 1024 and fewer runs for 1M");
    app.add_flag("!--no-reference", reference, "Do not time the naive reference");
    app.add_flag("--main-only", main_only, "Only the main table (no alternate scene, frozen geometry or reference)");
    app.add_option("--json", json, "Write results as JSON here");
    std::string ply, workspace;
    app.add_option("--ply", ply, "Time this trained model instead (needs --workspace)")->check(CLI::ExistingFile);
    app.add_option("--workspace", workspace, "Workspace whose undistorted cameras --ply is rendered from")
        ->check(CLI::ExistingDirectory);
    int exit_code = 0;
    if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
    if (ply.empty() != workspace.empty()) carf::ThrowInput("--ply and --workspace go together");
    nlohmann::json j;
    j["threads"] = carf::ThreadPool::Global().num_threads();
    if (!ply.empty()) {
      const GaussianSet g = ReadGaussiansPly(std::filesystem::path(ply));
      const NamedCameras cameras = WorkspaceCameras(workspace, {});
      if (g.size() == 0) carf::ThrowInput("{}: no Gaussians", ply);
      if (cameras.empty()) carf::ThrowInput("{}: no registered cameras", workspace);
      const PlyResult res = MeasurePly(g, cameras, runs);
      fmt::print("{}: {} Gaussians (SH degree {}), {} views, first {}x{}, {} rounds\n", ply, res.gaussians,
                 g.sh_degree, res.views, res.width, res.height, res.runs);
      fmt::print("per view: forward {:.2f} ms (min {:.2f}), forward+backward {:.2f} ms (min {:.2f})\n",
                 res.forward_ms, res.min_forward_ms, res.forward_backward_ms, res.min_forward_backward_ms);
      j["ply"] = {{"path", ply}, {"gaussians", res.gaussians}, {"sh_degree", g.sh_degree}, {"views", res.views},
                  {"width", res.width}, {"height", res.height}, {"runs", res.runs},
                  {"forward_ms_per_view", res.forward_ms}, {"forward_backward_ms_per_view", res.forward_backward_ms},
                  {"min_forward_ms_per_view", res.min_forward_ms},
                  {"min_forward_backward_ms_per_view", res.min_forward_backward_ms}};
      if (!json.empty()) carf::WriteFileAtomic(json, j.dump(2) + "\n");
      return 0;
    }
    const std::vector<int> ns = ParseList(gaussians), ss = ParseList(sizes), cs = ParseList(channels);
    {
      // Shared machines: record how busy this one was when the run started.
      std::ifstream loadavg("/proc/loadavg");
      std::string load;
      if (loadavg && std::getline(loadavg, load)) j["loadavg_at_start"] = load;
    }
    j["scene"] = "box z 3..8, median 1-sigma footprint 30 px^2 at 512, opacity 0.05..0.95, SH degree 3";
    j["results"] = nlohmann::json::array();
    fmt::print("threads: {}\n", carf::ThreadPool::Global().num_threads());
    fmt::print("{:>9} {:>6} {:>3} {:>9} {:>10} {:>12} {:>15}\n", "gaussians", "size", "C", "visible", "forward_ms",
               "fwd+bwd_ms", "tile_pairs");
    // The targets' case (100k Gaussians at 512x512), when measured.
    double target_rgb_ms = 0, target_c1_ms = 0, target_c1_channel_only_ms = 0;
    for (int n : ns) {
      const GaussianSet g = BenchScene(n, 42);
      for (int s : ss) {
        if (skip_slow && n >= 1000000 && s >= 1024) continue;
        for (int c : cs) {
          const int r = (skip_slow && n >= 1000000) ? std::max(1, runs / 3) : runs;
          const Result res = Measure(g, s, c, r);
          fmt::print("{:>9} {:>6} {:>3} {:>9} {:>10.1f} {:>12.1f} {:>15}\n", res.gaussians, res.size, res.channels,
                     res.visible, res.forward_ms, res.forward_backward_ms, res.tile_pairs);
          std::fflush(stdout);
          if (n == 100000 && s == 512 && c == 3) target_rgb_ms = res.forward_backward_ms;
          if (n == 100000 && s == 512 && c == 1) target_c1_ms = res.forward_backward_ms;
          j["results"].push_back({{"gaussians", res.gaussians}, {"width", s}, {"height", s}, {"channels", c},
                                  {"runs", res.runs}, {"forward_ms", res.forward_ms},
                                  {"forward_backward_ms", res.forward_backward_ms}, {"visible", res.visible},
                                  {"tile_pairs", res.tile_pairs}});
        }
      }
    }
    if (!main_only) {
      // The same targets on a scene whose drawn (3-sigma) footprints cover 30 px^2.
      const GaussianSet g = BenchScene(100000, 42, 3.0);
      j["alternate_scene"] = nlohmann::json::array();
      for (int c : {1, 3}) {
        const Result res = Measure(g, 512, c, runs);
        fmt::print("3-sigma footprint 30 px^2: 100000 Gaussians 512 C={}: forward {:.1f} ms, fwd+bwd {:.1f} ms\n", c,
                   res.forward_ms, res.forward_backward_ms);
        j["alternate_scene"].push_back({{"footprint_sigma", 3}, {"gaussians", 100000}, {"width", 512}, {"height", 512},
                                        {"channels", c}, {"forward_ms", res.forward_ms},
                                        {"forward_backward_ms", res.forward_backward_ms}});
      }
    }
    if (!main_only) {
      // The referring stage's C = 1 renders with frozen geometry, on the
      // targets' 100k scene at 512 (and the 1M scene unless skipped).
      j["frozen_geometry"] = nlohmann::json::array();
      fmt::print("frozen geometry, C = 1 (referring logits):\n{:>9} {:>6} {:>18} {:>10} {:>14} {:>16} {:>10} {:>9}\n",
                 "gaussians", "size", "chan-only fwd+bwd", "capture", "weights fwd", "weights fwd+bwd", "entries",
                 "MB");
      for (int n : {100000, 1000000}) {
        if (std::find(ns.begin(), ns.end(), n) == ns.end()) continue;
        const GaussianSet g = BenchScene(n, 42);
        const FrozenResult f = MeasureFrozen(g, 512, n >= 1000000 && skip_slow ? std::max(1, runs / 3) : runs);
        if (n == 100000) target_c1_channel_only_ms = f.channel_only_ms;
        fmt::print("{:>9} {:>6} {:>15.1f} ms {:>7.1f} ms {:>11.1f} ms {:>13.1f} ms {:>10} {:>9.1f}\n", n, 512,
                   f.channel_only_ms, f.capture_ms, f.weights_render_ms, f.weights_both_ms, f.entries,
                   f.bytes / 1048576.0);
        j["frozen_geometry"].push_back({{"gaussians", n}, {"width", 512}, {"height", 512}, {"channels", 1},
                                        {"channel_only_forward_backward_ms", f.channel_only_ms},
                                        {"capture_ms", f.capture_ms}, {"weights_forward_ms", f.weights_render_ms},
                                        {"weights_forward_backward_ms", f.weights_both_ms},
                                        {"weight_entries", f.entries}, {"weight_bytes", f.bytes}});
      }
    }
    if (target_rgb_ms > 0) {
      // The targets on their case, from the rows above (one run).
      nlohmann::json t = {{"rgb_forward_backward_ms", target_rgb_ms}, {"rgb_under_150_ms", target_rgb_ms < 150}};
      fmt::print("targets, 100k Gaussians at 512x512: RGB fwd+bwd {:.1f} ms (< 150 ms: {})", target_rgb_ms,
                 target_rgb_ms < 150 ? "met" : "not met");
      if (target_c1_ms > 0) {
        t["c1_full_gradients_ratio"] = target_c1_ms / target_rgb_ms;
        fmt::print("; C = 1 full gradients {:.0f} % of RGB", 100 * target_c1_ms / target_rgb_ms);
      }
      if (target_c1_channel_only_ms > 0) {
        t["c1_channel_only_ratio"] = target_c1_channel_only_ms / target_rgb_ms;
        fmt::print("; C = 1 channel-only (frozen geometry) {:.0f} %", 100 * target_c1_channel_only_ms / target_rgb_ms);
      }
      fmt::print(" (target: C = 1 at most 70 %)\n");
      j["targets"] = t;
    }
    if (reference && !main_only && !ns.empty() && !ss.empty()) {
      // The naive per-pixel reference (forward only) on the smallest case.
      const int n = *std::min_element(ns.begin(), ns.end()), s = *std::min_element(ss.begin(), ss.end());
      const GaussianSet g = BenchScene(n, 42);
      const RasterCamera cam = BenchCamera(s);
      const auto t0 = std::chrono::steady_clock::now();
      const auto ref = testing::ReferenceRasterize(ShInputs(g), cam, {0, 0, 0});
      const double ref_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const Result fast = Measure(g, s, 3, runs);
      RasterContext<float> ctx;
      RasterOutput<float> out;
      RasterizeForward(ShInputs(g), cam, {}, &ctx, &out);
      double max_err = 0;
      for (size_t i = 0; i < out.image.size(); ++i) max_err = std::max(max_err, double(std::abs(out.image[i] - ref.image[i])));
      fmt::print("naive reference, {} Gaussians at {}x{} RGB: forward {:.1f} ms vs {:.1f} ms tiled ({:.0f}x), max abs diff {:.2e}\n",
                 n, s, s, ref_ms, fast.forward_ms, ref_ms / fast.forward_ms, max_err);
      j["reference"] = {{"gaussians", n}, {"width", s}, {"height", s}, {"channels", 3}, {"naive_forward_ms", ref_ms},
                        {"tiled_forward_ms", fast.forward_ms}, {"speedup", ref_ms / fast.forward_ms},
                        {"max_abs_diff", max_err}};
    }
    if (!json.empty()) carf::WriteFileAtomic(json, j.dump(2) + "\n");
    return 0;
  });
}
