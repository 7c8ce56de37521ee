// The referring field's training throughput on the GPU (scripts/gpu_check.sh
// runs it): steps/s of DeviceTrainer for a seeded scene of N Gaussians
// (default 1M) rendered at W x H (default 1000 x 700, LERF's scale) with the
// paper's model (d = 128, MiniLM-sized word states), two GCLA views and the
// contrastive loss over four queries of two objects; renders from captured
// weights. Then the agreement check: the CPU Trainer and DeviceTrainer run
// the same steps (the same draws) from the same state on a small scene, and
// their mean losses over the last steps are printed side by side.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <memory>
#include <utility>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

#include "bench_scene.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/refer/device_trainer.h"
#include "carf/refer/device_view_renderer.h"
#include "carf/refer/view_renderer.h"

namespace {

using namespace carf;
using namespace carf::refer;
using Clock = std::chrono::steady_clock;

struct BenchProblem {
  splat::GaussianSet gaussians;
  std::vector<splat::RasterCamera> cameras;
  TrainingSet set;
};

// Views around the scene's axis (small rotations about y), queries with a
// disc-shaped mask per view; every view pairs with every other.
BenchProblem MakeProblem(int n, int width, int height, int views) {
  BenchProblem p;
  p.gaussians = splat::bench::BenchScene(n, 42, 1.0, static_cast<float>(width) / height);
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (int v = 0; v < views; ++v) {
    splat::RasterCamera c = splat::bench::BenchCamera(width, height);
    const double a = 0.03 * (v - 0.5 * (views - 1));
    c.cam_from_world_rotation = {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)};
    c.cam_from_world_translation = {-5.5 * std::sin(a), 0, 5.5 * (1 - std::cos(a))};
    p.cameras.push_back(c);
    TrainView tv;
    tv.name = fmt::format("view{}", v);
    tv.width = width;
    tv.height = height;
    tv.camera = RowVec<float>::Zero(kCameraDescriptorSize);
    tv.camera[0] = static_cast<float>(a);
    p.set.views.push_back(tv);
  }
  p.set.positions.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) p.set.positions(i, k) = (p.gaussians.means[3 * i + k] - (k == 2 ? 5.5f : 0.0f)) / 3.0f;
  }
  p.set.objects = {"bowl", "cup"};
  p.set.partners.resize(static_cast<size_t>(views));
  for (int q = 0; q < 4; ++q) {
    TrainQuery tq;
    tq.id = fmt::format("q{}", q);
    tq.object = q / 2;
    tq.words.resize(8, 384);
    for (int r = 0; r < tq.words.rows(); ++r) {
      for (int c = 0; c < tq.words.cols(); ++c) tq.words(r, c) = normal(rng);
    }
    const double cx = (q / 2 == 0 ? 0.35 : 0.65) * width, cy = 0.5 * height, radius = 0.15 * height;
    for (int v = 0; v < views; ++v) {
      tq.mask_views.push_back(v);
      std::vector<uint8_t> mask(static_cast<size_t>(width) * height);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
          mask[static_cast<size_t>(y) * width + x] = std::hypot(x - cx, y - cy) < radius ? 255 : 0;
        }
      }
      tq.masks.push_back(std::move(mask));
      for (int w = v + 1; w < views; ++w) tq.pairs.emplace_back(v, w);
    }
    p.set.queries.push_back(std::move(tq));
  }
  for (int v = 0; v < views; ++v) {
    for (int w = 0; w < views; ++w) {
      if (w != v) p.set.partners[static_cast<size_t>(v)].push_back(w);
    }
  }
  return p;
}

TrainOptions BenchOptions() {
  TrainOptions o;
  o.steps = 1 << 30;
  o.views = 2;
  return o;
}

std::vector<int> AllViews(const BenchProblem& p) {
  std::vector<int> v(p.cameras.size());
  for (size_t i = 0; i < v.size(); ++i) v[i] = static_cast<int>(i);
  return v;
}

int Run(int argc, char** argv) {
  CLI::App app{"Referring-field training throughput on the GPU"};
  int gaussians = 1000000, width = 1000, height = 700, views = 4, steps = 100;
  int compare_gaussians = 20000, compare_steps = 200, compare_size = 256;
  std::string json;
  app.add_option("--gaussians", gaussians, "Scene size")->capture_default_str();
  app.add_option("--width", width, "Image width")->capture_default_str();
  app.add_option("--height", height, "Image height")->capture_default_str();
  app.add_option("--views", views, "Training views (captured weights)")->capture_default_str();
  app.add_option("--steps", steps, "Timed GPU steps")->capture_default_str();
  app.add_option("--compare-gaussians", compare_gaussians, "Scene size of the CPU / GPU agreement run")
      ->capture_default_str();
  app.add_option("--compare-steps", compare_steps, "Steps of the agreement run (0: none)")->capture_default_str();
  app.add_option("--compare-size", compare_size, "Image side of the agreement run")->capture_default_str();
  app.add_option("--json", json, "Write results as JSON here");
  int exit_code = 0;
  if (!ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  if (!DeviceFieldAvailable()) ThrowInput("no usable CUDA device (or no CUDA backend in this build)");
  nlohmann::json out;

  {
    const BenchProblem p = MakeProblem(gaussians, width, height, views);
    const FieldLayout layout = FieldLayout::Build(FieldConfig(), static_cast<size_t>(gaussians));
    DeviceViewRenderer renderer(p.gaussians, p.cameras);
    renderer.CaptureWeights(AllViews(p), size_t{1} << 40);
    DeviceTrainer trainer(layout, BenchOptions(), p.set, renderer);
    TrainerState state = InitialTrainerState(layout, 1);
    trainer.Step(&state);  // warm-up: allocations, uploads
    const auto t0 = Clock::now();
    double loss = 0;
    for (int i = 0; i < steps; ++i) loss = trainer.Step(&state).losses.total;
    trainer.Sync(&state);
    const double rate = steps / std::chrono::duration<double>(Clock::now() - t0).count();
    const double field_mb = static_cast<double>(trainer.objective().DeviceBytes()) / 1048576.0;
    const double cache_mb = static_cast<double>(renderer.cache_bytes()) / 1048576.0;
    fmt::print("field training, {} Gaussians at {}x{}, {} views: GPU {:.1f} steps/s ({:.2f} ms/step); device memory: "
               "step buffers {:.0f} MB + captured weights {:.0f} MB; last loss {:.4f}\n",
               gaussians, width, height, views, rate, 1000.0 / rate, field_mb, cache_mb, loss);
    out["throughput"] = {{"gaussians", gaussians}, {"width", width}, {"height", height}, {"views", views},
                         {"steps", steps}, {"gpu_steps_per_second", rate}, {"step_buffers_mb", field_mb},
                         {"captured_weights_mb", cache_mb}};
  }

  if (compare_steps > 0) {
    const BenchProblem p = MakeProblem(compare_gaussians, compare_size, compare_size, 3);
    const FieldLayout layout = FieldLayout::Build(FieldConfig(), static_cast<size_t>(compare_gaussians));
    const int tail = std::max(1, compare_steps / 4);
    auto mean_tail = [&](auto&& step) {
      double sum = 0;
      for (int i = 0; i < compare_steps; ++i) {
        const double l = step();
        if (i >= compare_steps - tail) sum += l;
      }
      return sum / tail;
    };
    // compare_steps steps from seed 3's state: the mean loss of the tail and the steps/s.
    auto agree = [&](auto& renderer, auto make_trainer) {
      renderer.CaptureWeights(AllViews(p), size_t{1} << 40);
      auto trainer = make_trainer(renderer);
      TrainerState state = InitialTrainerState(layout, 3);
      const auto t0 = Clock::now();
      const double loss = mean_tail([&] { return trainer->Step(&state).losses.total; });
      return std::pair{loss, compare_steps / std::chrono::duration<double>(Clock::now() - t0).count()};
    };
    ViewRenderer cpu_renderer(p.gaussians, p.cameras);
    DeviceViewRenderer gpu_renderer(p.gaussians, p.cameras);
    const auto [cpu_loss, cpu_rate] = agree(cpu_renderer, [&](ViewRenderer& r) {
      return std::make_unique<Trainer>(layout, BenchOptions(), p.set, r);
    });
    const auto [gpu_loss, gpu_rate] = agree(gpu_renderer, [&](DeviceViewRenderer& r) {
      return std::make_unique<DeviceTrainer>(layout, BenchOptions(), p.set, r);
    });
    fmt::print("agreement, {} Gaussians at {}x{}, {} steps from the same state: mean loss of the last {} steps CPU "
               "{:.5f}, GPU {:.5f} (difference {:.2e}); CPU {:.2f} steps/s, GPU {:.1f} steps/s\n",
               compare_gaussians, compare_size, compare_size, compare_steps, tail, cpu_loss, gpu_loss,
               gpu_loss - cpu_loss, cpu_rate, gpu_rate);
    out["agreement"] = {{"gaussians", compare_gaussians}, {"size", compare_size}, {"steps", compare_steps},
                        {"tail", tail}, {"cpu_mean_loss", cpu_loss}, {"gpu_mean_loss", gpu_loss},
                        {"cpu_steps_per_second", cpu_rate}, {"gpu_steps_per_second", gpu_rate}};
  }
  if (!json.empty()) WriteFileAtomic(json, out.dump(2) + "\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return carf::RunApp("carf_bench_field_cuda", [&] { return Run(argc, argv); }); }
