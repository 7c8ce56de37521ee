// Benchmark of the CUDA rasterizer (scripts/bench_raster_cuda.sh runs it):
// forward and forward+backward times of the device-resident API
// (device_raster.h: inputs and outputs stay on the GPU, as in a device
// trainer) and of the host API (copies in and out per call), with the device
// memory each case holds, on the seeded scenes of the CPU benchmark
// (bench_scene.h). Cases: RGB from SH degree 3 with the full backward; one
// feature channel with the full and with the channel-only backward.
#include <CLI/CLI.hpp>
#include <cuda_runtime.h>
#include <fmt/format.h>

#include <chrono>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench_scene.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/splat/device_raster.h"
#include "carf/splat/device_weights.h"
#include "carf/splat/rasterizer.h"

namespace {

using namespace carf::splat;
using Clock = std::chrono::steady_clock;

void Check(cudaError_t status, const char* what) {
  if (status != cudaSuccess) carf::ThrowError("bench: {} failed: {}", what, cudaGetErrorString(status));
}

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

struct DeviceCopy {
  float* ptr = nullptr;
  explicit DeviceCopy(const std::vector<float>& v) {
    Check(cudaMalloc(&ptr, std::max<size_t>(1, v.size()) * sizeof(float)), "cudaMalloc");
    Check(cudaMemcpy(ptr, v.data(), v.size() * sizeof(float), cudaMemcpyHostToDevice), "cudaMemcpy");
  }
  ~DeviceCopy() { cudaFree(ptr); }
};

struct Case {
  std::string name;
  int gaussians, width, height, channels;
  bool channel_only;
};

struct Row {
  Case c;
  double device_fwd_ms = 0, device_both_ms = 0, host_fwd_ms = 0, host_both_ms = 0;
  double context_mib = 0, inputs_mib = 0;
  // Channel-only cases: the captured weights' render and backward (the
  // referring stage's frozen-geometry path), and the weights' memory.
  double weights_fwd_ms = 0, weights_both_ms = 0, weights_mib = 0;
};

Row Measure(const Case& c, int runs) {
  Row row{c};
  const float aspect = static_cast<float>(c.width) / c.height;
  const GaussianSet g = bench::BenchScene(c.gaussians, 42, 1.0, aspect);
  const RasterCamera cam = bench::BenchCamera(c.width, c.height);
  RasterOptions opt;
  opt.device = RasterDevice::kCuda;
  opt.channel_grads_only = c.channel_only;
  opt.render_depth = false;
  const RasterInputs<float> host_in = c.channels == 3 ? ShInputs(g) : ExtraInputs(g);
  const size_t plane = static_cast<size_t>(c.width) * c.height;
  const std::vector<float> dimage = bench::PixelGradients(plane * c.channels);

  // Device-resident.
  DeviceCopy means(g.means), scales(g.log_scales), rots(g.rotations), ops(g.logit_opacities);
  DeviceCopy channels(c.channels == 3 ? g.sh : g.extra), d_image(dimage);
  RasterInputs<float> in = host_in;
  in.means = means.ptr;
  in.log_scales = scales.ptr;
  in.rotations = rots.ptr;
  in.logit_opacities = ops.ptr;
  (c.channels == 3 ? in.sh : in.features) = channels.ptr;
  row.inputs_mib = (g.means.size() + g.log_scales.size() + g.rotations.size() + g.logit_opacities.size() +
                    (c.channels == 3 ? g.sh.size() : g.extra.size()) + dimage.size()) *
                   4.0 / 1048576.0;
  RasterContext<float> ctx;
  DeviceRasterOutput out;
  DeviceRasterGradients grads;
  RasterOutputGrads<float> og;
  og.image = d_image.ptr;
  std::vector<double> fwd, both;
  for (int r = 0; r <= runs; ++r) {  // run 0 allocates the buffers
    Check(cudaDeviceSynchronize(), "sync");
    const auto t0 = Clock::now();
    RasterizeForwardOnDevice(in, cam, opt, &ctx, &out);
    Check(cudaDeviceSynchronize(), "sync");
    const auto t1 = Clock::now();
    RasterizeBackwardOnDevice(in, cam, opt, og, &ctx, &grads);
    Check(cudaDeviceSynchronize(), "sync");
    const auto t2 = Clock::now();
    if (r > 0) {
      fwd.push_back(Ms(t0, t1));
      both.push_back(Ms(t0, t2));
    }
  }
  row.device_fwd_ms = bench::Median(fwd);
  row.device_both_ms = bench::Median(both);
  row.context_mib = DeviceRasterBytes(ctx) / 1048576.0;
  if (c.channel_only) {
    DeviceCompositingWeights weights;
    CaptureCompositingWeightsOnDevice(ctx, &weights);
    float* image = nullptr;
    float* dvalues = nullptr;
    Check(cudaMalloc(&image, plane * c.channels * sizeof(float)), "cudaMalloc");
    Check(cudaMalloc(&dvalues, static_cast<size_t>(c.gaussians) * c.channels * sizeof(float)), "cudaMalloc");
    fwd.clear();
    both.clear();
    for (int r = 0; r <= runs; ++r) {
      Check(cudaDeviceSynchronize(), "sync");
      const auto t0 = Clock::now();
      RenderWithWeightsOnDevice(weights, channels.ptr, c.channels, image);
      Check(cudaDeviceSynchronize(), "sync");
      const auto t1 = Clock::now();
      RenderWithWeightsBackwardOnDevice(weights, d_image.ptr, c.channels, dvalues);
      Check(cudaDeviceSynchronize(), "sync");
      const auto t2 = Clock::now();
      if (r > 0) {
        fwd.push_back(Ms(t0, t1));
        both.push_back(Ms(t0, t2));
      }
    }
    row.weights_fwd_ms = bench::Median(fwd);
    row.weights_both_ms = bench::Median(both);
    row.weights_mib = weights.bytes() / 1048576.0;
    cudaFree(image);
    cudaFree(dvalues);
  }

  // Host API: the same work plus the copies.
  RasterContext<float> hctx;
  RasterOutput<float> hout;
  RasterGradients<float> hgrads;
  RasterOutputGrads<float> hog;
  hog.image = dimage.data();
  fwd.clear();
  both.clear();
  for (int r = 0; r <= runs; ++r) {
    const auto t0 = Clock::now();
    RasterizeForward(host_in, cam, opt, &hctx, &hout);
    const auto t1 = Clock::now();
    RasterizeBackward(host_in, cam, opt, hog, &hctx, &hgrads);
    const auto t2 = Clock::now();
    if (r > 0) {
      fwd.push_back(Ms(t0, t1));
      both.push_back(Ms(t0, t2));
    }
  }
  row.host_fwd_ms = bench::Median(fwd);
  row.host_both_ms = bench::Median(both);
  return row;
}

int Run(int argc, char** argv) {
  CLI::App app{"Benchmark of the CUDA rasterizer"};
  int runs = 10;
  std::string json;
  bool quick = false;
  app.add_option("--runs", runs, "Timed runs per case (median reported)")->capture_default_str();
  app.add_flag("--quick", quick, "Small cases only (a smoke run)");
  app.add_option("--json", json, "Write results as JSON here");
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  if (!DeviceRasterAvailable()) carf::ThrowInput("no usable CUDA device (or no CUDA backend in this build)");
  cudaDeviceProp prop{};
  Check(cudaGetDeviceProperties(&prop, 0), "cudaGetDeviceProperties");
  std::vector<Case> cases = {
      {"rgb", 100000, 512, 512, 3, false},
      {"rgb", 1000000, 1920, 1080, 3, false},
      {"c1_full", 1000000, 1920, 1080, 1, false},
      {"c1_channel_only", 1000000, 1920, 1080, 1, true},
  };
  if (quick) cases = {{"rgb", 10000, 256, 256, 3, false}, {"c1_channel_only", 10000, 256, 256, 1, true}};
  nlohmann::json rows = nlohmann::json::array();
  fmt::print("CUDA rasterizer on {} (median of {} runs; ms)\n", prop.name, runs);
  fmt::print("{:<16} {:>9} {:>10} {:>10} {:>12} {:>10} {:>12} {:>11}\n", "case", "gaussians", "image", "dev fwd",
             "dev fwd+bwd", "host fwd", "host fwd+bwd", "device MiB");
  for (const Case& c : cases) {
    const Row r = Measure(c, runs);
    fmt::print("{:<16} {:>9} {:>10} {:>10.2f} {:>12.2f} {:>10.2f} {:>12.2f} {:>11.1f}\n", c.name, c.gaussians,
               fmt::format("{}x{}", c.width, c.height), r.device_fwd_ms, r.device_both_ms, r.host_fwd_ms,
               r.host_both_ms, r.context_mib + r.inputs_mib);
    if (c.channel_only)
      fmt::print("{:<16} {:>9} {:>10} {:>10.2f} {:>12.2f} {:>10} {:>12} {:>11.1f}   (captured weights)\n",
                 c.name + "_cached", c.gaussians, fmt::format("{}x{}", c.width, c.height), r.weights_fwd_ms,
                 r.weights_both_ms, "-", "-", r.weights_mib);
    rows.push_back({{"case", c.name},
                    {"weights_forward_ms", r.weights_fwd_ms}, {"weights_forward_backward_ms", r.weights_both_ms},
                    {"weights_mib", r.weights_mib}, {"gaussians", c.gaussians}, {"width", c.width}, {"height", c.height},
                    {"channels", c.channels}, {"channel_grads_only", c.channel_only},
                    {"device_forward_ms", r.device_fwd_ms}, {"device_forward_backward_ms", r.device_both_ms},
                    {"host_forward_ms", r.host_fwd_ms}, {"host_forward_backward_ms", r.host_both_ms},
                    {"context_mib", r.context_mib}, {"inputs_mib", r.inputs_mib}});
  }
  if (!json.empty())
    carf::WriteFileAtomic(json, nlohmann::json{{"device", prop.name}, {"runs", runs}, {"rows", rows}}.dump(2) + "\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return carf::RunApp("carf_bench_raster_cuda", [&] { return Run(argc, argv); }); }
