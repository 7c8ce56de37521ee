// Pretraining throughput on the GPU (scripts/gpu_check.sh runs it): steps/s
// of TrainStep on CUDA for a seeded scene of N Gaussians at W x H (default
// 1M at 1296 x 968, about 1.25 MP, where the target is >= 40 steps/s),
// against a few CPU steps of the same scene side by side. The target image
// is a render of the scene itself with its colours perturbed, so the loss
// and every gradient are non-trivial; densification is off (a throughput
// figure for a fixed N, as in the rasterizer benchmark). Then the agreement
// check: --compare-steps of the default schedule (densification on) on a
// small scene, on the CPU and on the GPU from the same state, with their
// final PSNR, mean loss over the last steps and Gaussian counts side by side.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

#include "bench_scene.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/gs_train/trainer.h"
#include "carf/splat/device_raster.h"

namespace {

using namespace carf;
using Clock = std::chrono::steady_clock;

double StepsPerSecond(splat::RasterDevice device, const gs_train::TrainOptions& o, const splat::GaussianSet& initial,
                      const splat::RasterCamera& cam, const fitting::ViewImage& target, int steps) {
  gs_train::TrainerState state;
  state.Initialise(initial, 0);
  gs_train::TrainScratch scratch;
  scratch.raster.device = device;
  gs_train::TrainStep(o, 5.0, cam, target, &state, &scratch);  // warm-up: allocations, upload
  const auto t0 = Clock::now();
  for (int i = 0; i < steps; ++i) gs_train::TrainStep(o, 5.0, cam, target, &state, &scratch);
  gs_train::SyncTrainerState(&scratch, &state);  // the steps' results on the host, as a stage would need
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  return steps / s;
}

struct Agreement {
  double tail_loss = 0, psnr = 0, seconds = 0;
  size_t gaussians = 0;
};

// `steps` steps of the default schedule on one view (densification every
// 100 steps after step 500: three rounds in the default 800); the mean loss
// of the last quarter.
Agreement RunSchedule(splat::RasterDevice device, int steps, const splat::GaussianSet& initial,
                      const splat::RasterCamera& cam, const fitting::ViewImage& target) {
  gs_train::TrainOptions o;
  o.steps = steps;
  gs_train::TrainerState state;
  state.Initialise(initial, 0);
  gs_train::TrainScratch scratch;
  scratch.raster.device = device;
  Agreement a;
  const int tail = std::max(1, steps / 4);
  const auto t0 = Clock::now();
  for (int i = 0; i < steps; ++i) {
    const gs_train::StepReport r = gs_train::TrainStep(o, 5.0, cam, target, &state, &scratch);
    if (i >= steps - tail) a.tail_loss += r.loss / tail;
    a.psnr = r.psnr;
    a.gaussians = r.num_gaussians;
  }
  gs_train::SyncTrainerState(&scratch, &state);
  a.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return a;
}

int Run(int argc, char** argv) {
  CLI::App app{"Pretraining throughput on the GPU"};
  int gaussians = 1000000, width = 1296, height = 968, steps = 200, cpu_steps = 2;
  int compare_steps = 800, compare_gaussians = 20000, compare_size = 256;
  std::string json;
  app.add_option("--compare-steps", compare_steps, "Steps of the CPU / GPU agreement run (0: none)")
      ->capture_default_str();
  app.add_option("--compare-gaussians", compare_gaussians, "Initial scene size of the agreement run")
      ->capture_default_str();
  app.add_option("--compare-size", compare_size, "Image side of the agreement run")->capture_default_str();
  app.add_option("--gaussians", gaussians, "Scene size")->capture_default_str();
  app.add_option("--width", width, "Image width")->capture_default_str();
  app.add_option("--height", height, "Image height")->capture_default_str();
  app.add_option("--steps", steps, "Timed GPU steps")->capture_default_str();
  app.add_option("--cpu-steps", cpu_steps, "Timed CPU steps (0: none)")->capture_default_str();
  app.add_option("--json", json, "Write results as JSON here");
  int exit_code = 0;
  if (!ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  if (!splat::DeviceRasterAvailable()) ThrowInput("no usable CUDA device (or no CUDA backend in this build)");
  const splat::GaussianSet scene =
      splat::bench::BenchScene(gaussians, 42, 1.0, static_cast<float>(width) / height);
  const splat::RasterCamera cam = splat::bench::BenchCamera(width, height);
  // Target: the scene with its SH perturbed, rendered once.
  splat::GaussianSet perturbed = scene;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  for (float& v : perturbed.sh) v += u(rng);
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterOptions raster;
  raster.device = splat::RasterDevice::kCuda;
  raster.render_depth = false;
  splat::RasterizeForward(splat::ShInputs(perturbed), cam, raster, &ctx, &out);
  fitting::ViewImage target;
  target.width = width;
  target.height = height;
  target.rgb = out.image;
  gs_train::TrainOptions o;
  o.steps = 1 << 30;
  o.densify_until = 0;  // fixed N
  o.sh_degree_interval = 1 << 30;
  const double gpu = StepsPerSecond(splat::RasterDevice::kCuda, o, scene, cam, target, steps);
  const double cpu = cpu_steps > 0 ? StepsPerSecond(splat::RasterDevice::kCpu, o, scene, cam, target, cpu_steps) : 0;
  fmt::print("pretraining, {} Gaussians at {}x{}: GPU {:.1f} steps/s ({:.2f} ms/step); CPU {:.3f} steps/s\n",
             gaussians, width, height, gpu, 1000.0 / gpu, cpu);
  nlohmann::json result{{"gaussians", gaussians}, {"width", width}, {"height", height},
                     {"gpu_steps_per_second", gpu}, {"cpu_steps_per_second", cpu},
                     {"gpu_steps", steps}, {"cpu_steps", cpu_steps}};
  if (compare_steps > 0) {
    const splat::GaussianSet small = splat::bench::BenchScene(compare_gaussians, 43);
    const splat::RasterCamera scam = splat::bench::BenchCamera(compare_size);
    splat::GaussianSet shifted = small;
    for (float& v : shifted.sh) v += u(rng);
    splat::RasterizeForward(splat::ShInputs(shifted), scam, raster, &ctx, &out);
    fitting::ViewImage starget;
    starget.width = starget.height = compare_size;
    starget.rgb = out.image;
    const Agreement c = RunSchedule(splat::RasterDevice::kCpu, compare_steps, small, scam, starget);
    const Agreement g = RunSchedule(splat::RasterDevice::kCuda, compare_steps, small, scam, starget);
    fmt::print("agreement, {} steps of the default schedule from {} Gaussians at {}x{}: CPU PSNR {:.3f} dB, mean "
               "loss of the last steps {:.5f}, {} Gaussians ({:.1f} s); GPU {:.3f} dB, {:.5f}, {} Gaussians ({:.1f} s)\n",
               compare_steps, compare_gaussians, compare_size, compare_size, c.psnr, c.tail_loss, c.gaussians,
               c.seconds, g.psnr, g.tail_loss, g.gaussians, g.seconds);
    result["agreement"] = {{"steps", compare_steps}, {"gaussians", compare_gaussians}, {"size", compare_size},
                        {"cpu", {{"psnr", c.psnr}, {"tail_loss", c.tail_loss}, {"gaussians", c.gaussians}}},
                        {"gpu", {{"psnr", g.psnr}, {"tail_loss", g.tail_loss}, {"gaussians", g.gaussians}}}};
  }
  if (!json.empty()) WriteFileAtomic(json, result.dump(2) + "\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return carf::RunApp("carf_bench_train_cuda", [&] { return Run(argc, argv); }); }
