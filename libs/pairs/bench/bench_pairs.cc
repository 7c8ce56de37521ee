// Benchmark of the covisibility index and pair mining (scripts/bench_pairs.sh).
//
// One process measures one run, so that its peak RSS belongs to that run:
//   carf_bench_pairs run --input tracks|model|file [--images N] [--points M] --json FILE
// and a final call merges the runs, prints a table and writes the report:
//   carf_bench_pairs summarize --out docs/bench/pairs.json FILE...
//
// `tracks` times CovisibilityIndex::Build + CountSharedPoints + MinePairs on a
// prepared TrackTable; `model` times the same starting from an in-memory
// colmap::Reconstruction (what the stage does after reading the model), so
// its peak RSS includes the model itself; `file` also writes the model as
// .bin files and reads it back with the reader (read time reported apart).
// Generating the data is not timed.
// Threads: CARF_NUM_THREADS (the global pool).
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/app.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/thread_pool.h"
#include "carf/pairs/model_covisibility.h"
#include "carf/pairs/pair_mining.h"
#include "carf/pairs/synthetic_tracks.h"

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

constexpr double kTargetSeconds = 5.0;
constexpr double kTargetPeakMiB = 2048.0;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // KiB on Linux
}

double CurrentRssMiB() {
  std::ifstream statm("/proc/self/statm");
  long pages_total = 0, pages_resident = 0;
  statm >> pages_total >> pages_resident;
  return static_cast<double>(pages_resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

// 1-minute load average: these machines are shared, and a busy neighbour
// takes cores away from a multi-threaded run.
double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = 0.0;
  in >> load;
  return load;
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(colon + 2);
    }
  }
  return "unknown";
}

int Run(const std::string& input, uint32_t num_images, uint64_t num_points, const std::string& json_path,
        const fs::path& scratch_dir) {
  using namespace carf::pairs;
  if (input != "tracks" && input != "model" && input != "file") {
    carf::ThrowInput("--input must be tracks, model or file, got '{}'", input);
  }
  SyntheticTrackOptions synth;
  synth.num_images = num_images;
  synth.num_points = num_points;
  synth.duplicate_fraction = 0.001;
  json r;
  r["input"] = input;
  r["threads"] = carf::ThreadPool::Global().num_threads();
  r["num_images"] = num_images;
  r["num_points"] = num_points;
  r["load_average_at_start"] = LoadAverage();

  auto t = Clock::now();
  TrackTable tracks = MakeSyntheticTracks(synth);
  r["num_observations"] = tracks.num_observations();
  ModelCovisibility cov;
  double seconds_index = 0.0;
  if (input == "tracks") {
    std::vector<ViewInfo> views(num_images);
    for (uint32_t v = 0; v < num_images; ++v) views[v].image_id = v + 1;
    r["seconds_generate"] = Since(t);
    r["rss_before_mib"] = CurrentRssMiB();
    t = Clock::now();
    const CovisibilityIndex index = CovisibilityIndex::Build(std::move(tracks));
    r["seconds_build"] = Since(t);
    const auto t_count = Clock::now();
    cov.graph.pairs = index.CountSharedPoints();
    r["seconds_count"] = Since(t_count);
    for (uint32_t v = 0; v < num_images; ++v) views[v].num_points = index.NumPoints(v);
    cov.graph.views = std::move(views);
    cov.stats = index.stats();
    seconds_index = Since(t);
  } else if (input == "model") {
    const carf::colmap::Reconstruction rec = MakeReconstructionFromTracks(tracks);
    tracks = {};
    r["seconds_generate"] = Since(t);
    r["rss_before_mib"] = CurrentRssMiB();
    t = Clock::now();
    cov = ComputeModelCovisibility(rec);
    seconds_index = Since(t);
  } else {
    // Written as a binary model, then read back (the read is reported
    // separately; it is not part of the index target).
    const fs::path dir = scratch_dir / fmt::format("carf_bench_pairs_{}", ::getpid());
    {
      const carf::colmap::Reconstruction rec = MakeReconstructionFromTracks(tracks);
      tracks = {};
      carf::colmap::WriteReconstruction(rec, dir, carf::colmap::ModelFormat::kBinary);
    }
    r["seconds_generate"] = Since(t);
    r["rss_before_mib"] = CurrentRssMiB();
    t = Clock::now();
    const carf::colmap::Reconstruction rec = carf::colmap::ReadReconstruction(dir);
    r["seconds_read"] = Since(t);
    std::error_code ec;
    fs::remove_all(dir, ec);
    t = Clock::now();
    cov = ComputeModelCovisibility(rec);
    seconds_index = Since(t);
  }
  t = Clock::now();
  const MinedPairs mined = MinePairs(cov.graph, PairMiningOptions{});
  const double seconds_mine = Since(t);

  r["seconds_index_and_count"] = seconds_index;
  r["seconds_mine"] = seconds_mine;
  r["seconds_total"] = seconds_index + seconds_mine;
  r["peak_rss_mib"] = PeakRssMiB();
  r["num_covisible_pairs"] = mined.num_covisible_pairs;
  r["num_pairs_kept"] = mined.pairs.size();
  r["num_views_without_partner"] = mined.unpaired.size();
  r["duplicate_observations"] = cov.stats.duplicate_observations;
  carf::WriteFileAtomic(json_path, r.dump(2) + "\n");
  std::cout << fmt::format("{:6} threads={} total {:.3f} s (index+count {:.3f}, mine {:.3f}) peak RSS {:.0f} MiB\n",
                           input, r["threads"].get<int>(), seconds_index + seconds_mine, seconds_index,
                           seconds_mine, PeakRssMiB());
  return 0;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

int Summarize(const std::vector<std::string>& files, const std::string& out_path, const std::string& note) {
  std::vector<json> runs;
  for (const std::string& f : files) runs.push_back(json::parse(carf::ReadFile(f)));
  // Group by (input, threads), in the order first seen.
  std::vector<std::pair<std::string, int>> keys;
  std::map<std::pair<std::string, int>, std::vector<json>> groups;
  for (const json& r : runs) {
    const auto key = std::make_pair(r["input"].get<std::string>(), r["threads"].get<int>());
    if (!groups.count(key)) keys.push_back(key);
    groups[key].push_back(r);
  }
  json summary = json::array();
  std::string table;
  table += fmt::format("| {:6} | {:7} | {:4} | {:>9} | {:>13} | {:>7} | {:>12} | {:>12} | {:>15} | {:6} |\n", "input",
                       "threads", "runs", "total s", "index+count s", "mine s", "peak RSS MiB", "read model s",
                       "covisible pairs", "target");
  table += "|--------|---------|------|-----------|---------------|---------|--------------|--------------|"
           "-----------------|--------|\n";
  for (const auto& key : keys) {
    const std::vector<json>& g = groups[key];
    std::vector<double> total, index, mine, peak, read;
    for (const json& r : g) {
      total.push_back(r["seconds_total"]);
      index.push_back(r["seconds_index_and_count"]);
      mine.push_back(r["seconds_mine"]);
      peak.push_back(r["peak_rss_mib"]);
      read.push_back(r.value("seconds_read", 0.0));
    }
    const double peak_max = *std::max_element(peak.begin(), peak.end());
    const bool pass = Median(total) < kTargetSeconds && peak_max < kTargetPeakMiB;
    json s = {{"input", key.first},
              {"threads", key.second},
              {"runs", g.size()},
              {"num_images", g[0]["num_images"]},
              {"num_points", g[0]["num_points"]},
              {"num_observations", g[0]["num_observations"]},
              {"median_seconds_total", Median(total)},
              {"min_seconds_total", *std::min_element(total.begin(), total.end())},
              {"median_seconds_index_and_count", Median(index)},
              {"median_seconds_mine", Median(mine)},
              {"median_seconds_read_model", Median(read)},
              {"max_peak_rss_mib", peak_max},
              {"num_covisible_pairs", g[0]["num_covisible_pairs"]},
              {"num_pairs_kept", g[0]["num_pairs_kept"]},
              {"meets_target", pass}};
    summary.push_back(s);
    const std::string read_s = key.first == "file" ? fmt::format("{:.3f}", Median(read)) : "-";
    table += fmt::format("| {:6} | {:7} | {:4} | {:>9.3f} | {:>13.3f} | {:>7.3f} | {:>12.0f} | {:>12} | {:>15} | {:6} |\n",
                         key.first, key.second, g.size(), Median(total), Median(index), Median(mine), peak_max,
                         read_s, g[0]["num_covisible_pairs"].get<size_t>(), pass ? "pass" : "FAIL");
  }
  json report = {{"benchmark", "pairs"},
                 {"description",
                  "covisibility index + shared-point counts + pair mining (metric min, min overlap 0.3) on "
                  "synthetic trajectory tracks of length 2-10; median over runs, peak RSS of the whole process"},
                 {"target", {{"seconds", kTargetSeconds}, {"peak_rss_mib", kTargetPeakMiB}, {"threads", 2}}},
                 {"machine", {{"cpu", CpuModel()}, {"hardware_threads", std::thread::hardware_concurrency()}}},
                 {"note", note},
                 {"summary", summary},
                 {"runs", runs}};
  if (!out_path.empty()) carf::WriteFileAtomic(out_path, report.dump(2) + "\n");
  std::cout << table;
  return 0;
}

int Main(int argc, char** argv) {
  CLI::App app{"Benchmark of carf::pairs"};
  app.require_subcommand(1);
  std::string input = "tracks", json_path, out_path;
  uint32_t num_images = 10000;
  uint64_t num_points = 2000000;
  std::vector<std::string> files;
  CLI::App* run = app.add_subcommand("run", "Measure one run");
  std::string scratch = "/tmp";
  run->add_option("--input", input, "tracks | model | file")->capture_default_str();
  run->add_option("--scratch", scratch, "Folder for the model files of --input file")->capture_default_str();
  run->add_option("--images", num_images)->capture_default_str();
  run->add_option("--points", num_points)->capture_default_str();
  run->add_option("--json", json_path, "Result file")->required();
  CLI::App* summarize = app.add_subcommand("summarize", "Merge run files, print the table");
  std::string note;
  summarize->add_option("--out", out_path, "Report JSON");
  summarize->add_option("--note", note, "Free text stored in the report");
  summarize->add_option("files", files)->required();
  int exit_code = 0;
  if (!carf::ParseCommandLine(app, argc, argv, &exit_code)) return exit_code;
  if (*run) return Run(input, num_images, num_points, json_path, scratch);
  return Summarize(files, out_path, note);
}

}  // namespace

int main(int argc, char** argv) {
  return carf::RunApp("carf_bench_pairs", [&] { return Main(argc, argv); });
}
