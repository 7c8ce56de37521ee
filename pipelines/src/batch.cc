#include "carf/pipelines/batch.h"

#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/pipelines/process.h"
#include "slurm_client.h"

namespace carf::pipelines {

namespace {

// The workspace records of the pipeline's stages, in order, as the table shows them.
const std::vector<std::pair<std::string, std::string>>& RecordColumns() {
  static const std::vector<std::pair<std::string, std::string>> kColumns = {
      {"sfm", "sfm"},     {"pretrain", "pretrain"}, {"import_masks", "masks"}, {"mine_pairs", "pairs"},
      {"train", "train"}, {"render", "render"},     {"eval", "eval"}};
  return kColumns;
}

fs::path OptionalPath(const std::string& field, const fs::path& base) {
  if (field.empty() || field == "-") return {};
  return (base / field).lexically_normal();
}

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// carf_pipeline's command line for one scene. Values are given as
// --flag=value: a value that starts with "--" (an sbatch option) would
// otherwise be read as a flag.
std::vector<std::string> PipelineArgs(const SceneRow& row, const PipelineOptions& p) {
  std::vector<std::string> a = {row.images.string()};
  if (!row.queries.empty()) a.push_back(row.queries.string());
  a.push_back("--workspace=" + row.workspace.string());
  if (!row.masks.empty()) a.push_back("--masks=" + row.masks.string());
  if (!row.ground_truth.empty()) a.push_back("--ground-truth=" + row.ground_truth.string());
  if (!row.test_views.empty()) a.push_back("--test-views=" + row.test_views.string());
  a.push_back("--preset=" + p.preset);
  a.push_back("--device=" + p.device);
  if (p.single_camera) a.push_back("--single-camera");
  if (!p.from.empty()) a.push_back("--from=" + p.from);
  if (!p.to.empty()) a.push_back("--to=" + p.to);
  for (const std::string& s : p.stage_args) a.push_back("--stage-args=" + s);
  if (p.verbosity < 0) a.push_back("-q");
  if (p.verbosity > 0) a.push_back("-v");
  a.push_back("--executor=" + p.executor);
  if (p.executor == "slurm") {
    if (!p.partition.empty()) a.push_back("--partition=" + p.partition);
    a.push_back("--gpus-per-stage=" + std::to_string(p.gpus_per_stage));
    if (p.cpus_per_stage > 0) a.push_back("--cpus-per-stage=" + std::to_string(p.cpus_per_stage));
    for (const std::string& s : p.slurm_opts) a.push_back("--slurm-opt=" + s);
    if (p.wait) a.push_back("--wait");
    a.push_back(fmt::format("--probe-timeout={}", p.probe_timeout_s));
    if (p.skip_probe) a.push_back("--skip-probe");
  }
  return a;
}

// Jobs of the scene's last Slurm submission still queued or running, by stage.
std::map<std::string, std::string> ActiveJobs(const fs::path& workspace) {
  std::map<std::string, std::string> active;
  const fs::path file = workspace / "slurm/jobs.json";
  if (!fs::is_regular_file(file)) return active;
  try {
    const nlohmann::json doc = ReadJsonFile(file);
    std::map<std::string, std::string> stage_of;
    std::vector<std::string> ids;
    for (const nlohmann::json& j : doc.at("jobs")) {
      stage_of[j.at("job_id").get<std::string>()] = j.at("stage").get<std::string>();
      ids.push_back(j.at("job_id").get<std::string>());
    }
    for (const auto& [id, s] : slurm::Client::FromPath().States(ids)) {
      if (slurm::IsFinished(s.state)) continue;
      active[stage_of[id]] = s.state == "PENDING" ? "queued" : "running";
    }
  } catch (const std::exception&) {
    // No Slurm here any more, or a damaged record: the workspace records still say what is done.
  }
  return active;
}

}  // namespace

std::vector<SceneRow> ReadScenesTable(const fs::path& table) {
  if (!fs::is_regular_file(table)) ThrowInput("{}: no such scenes table", table.string());
  const fs::path base = fs::absolute(table).parent_path();
  std::ifstream in(table);
  std::vector<SceneRow> rows;
  std::map<std::string, int> by_name;
  int line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') continue;
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string x; std::getline(fields, x, '\t');) f.push_back(x);
    if (line.back() == '\t') f.emplace_back();
    if (rows.empty() && !f.empty() && f[0] == "images") continue;  // a header row
    const std::string where = fmt::format("{}:{}", table.string(), line_no);
    if (f.size() < 3 || f.size() > 6) {
      ThrowInput("{}: expected images<TAB>queries<TAB>workspace[<TAB>masks[<TAB>ground_truth[<TAB>test_views]]], got {} "
                 "column{}",
                 where, f.size(), f.size() == 1 ? "" : "s");
    }
    f.resize(6);
    SceneRow row;
    row.line = line_no;
    row.images = OptionalPath(f[0], base);
    row.queries = OptionalPath(f[1], base);
    row.workspace = OptionalPath(f[2], base);
    row.masks = OptionalPath(f[3], base);
    row.ground_truth = OptionalPath(f[4], base);
    row.test_views = OptionalPath(f[5], base);
    if (row.images.empty()) ThrowInput("{}: no images folder", where);
    if (row.workspace.empty()) ThrowInput("{}: no workspace", where);
    row.name = row.workspace.filename().string();
    if (const auto it = by_name.find(row.name); it != by_name.end()) {
      ThrowInput("{}: workspace {} has the name of line {}'s; give every scene a workspace of its own name", where,
                 row.workspace.string(), it->second);
    }
    by_name[row.name] = line_no;
    // What carf_pipeline would refuse before its first stage, said now with the line.
    PipelineOptions p;
    p.images_dir = row.images;
    p.queries_file = row.queries;
    p.masks_dir = row.masks;
    p.workspace = row.workspace;
    p.ground_truth = row.ground_truth;
    p.test_views_file = row.test_views;
    try {
      BuildStageGraph(ResolveDefaults(p));
    } catch (const InputError& e) {
      ThrowInput("{}: {}", where, e.what());
    }
    rows.push_back(row);
  }
  if (rows.empty()) ThrowInput("{}: no scenes (one row per scene: images<TAB>queries<TAB>workspace...)", table.string());
  return rows;
}

SceneResult DescribeScene(const SceneRow& row) {
  SceneResult r;
  r.row = row;
  const std::map<std::string, std::string> active = ActiveJobs(row.workspace);
  nlohmann::json stages = nlohmann::json::object();
  if (fs::is_regular_file(row.workspace / layout::kManifest)) {
    try {
      const nlohmann::json manifest = ReadJsonFile(row.workspace / layout::kManifest);
      if (manifest.is_object() && manifest.contains("stages") && manifest["stages"].is_object()) stages = manifest["stages"];
    } catch (const Error&) {
      // A damaged manifest: the scene's stages show as unknown; its pipeline's log says why.
    }
  }
  for (const auto& [stage, record] : RecordColumns()) {
    std::string status = "-";
    if (stages.contains(record) && stages[record].is_object() && stages[record].contains("status") &&
        stages[record]["status"].is_string()) {
      status = stages[record]["status"].get<std::string>();
    }
    if (const auto it = active.find(stage); it != active.end()) status = it->second;
    r.stages.emplace_back(stage, status);
  }
  const auto* eval = stages.contains("eval") ? &stages["eval"] : nullptr;
  if (eval && eval->is_object() && eval->contains("status") && (*eval)["status"] == "done" && eval->contains("results") &&
      (*eval)["results"].is_object() && (*eval)["results"].contains("miou_queries") &&
      (*eval)["results"]["miou_queries"].is_number()) {
    r.test_miou = (*eval)["results"]["miou_queries"].get<double>();
  }
  return r;
}

std::string FormatBatchTable(const std::vector<SceneResult>& results) {
  size_t width = 5;
  for (const SceneResult& r : results) width = std::max(width, r.row.name.size());
  std::string out = fmt::format("{:<{}}  {:>4}", "scene", width, "exit");
  for (const auto& [stage, record] : RecordColumns()) out += fmt::format("  {:<8}", record);
  out += fmt::format("  {:>8}  {:>8}\n", "mIoU", "seconds");
  for (const SceneResult& r : results) {
    out += fmt::format("{:<{}}  {:>4}", r.row.name, width, r.exit_code < 0 ? "-" : std::to_string(r.exit_code));
    for (const auto& [stage, status] : r.stages) out += fmt::format("  {:<8}", status);
    out += fmt::format("  {:>8}  {:>8.1f}\n", r.test_miou ? fmt::format("{:.4f}", *r.test_miou) : "-", r.seconds);
  }
  return out;
}

int RunBatch(const BatchOptions& given) {
  BatchOptions o = given;
  const std::vector<SceneRow> rows = ReadScenesTable(o.table);
  if (o.max_parallel < 1) ThrowInput("--max-parallel must be 1 or more, got {}", o.max_parallel);
  const fs::path stem = fs::absolute(o.table).parent_path() / o.table.stem();
  if (o.json.empty()) o.json = stem.string() + "_summary.json";
  if (o.logs.empty()) o.logs = stem.string() + "_logs";
  fs::create_directories(o.logs);
  if (o.pipeline.executor != "local" && o.pipeline.executor != "slurm") {
    ThrowInput("--executor {}: unknown (executors: local, slurm)", o.pipeline.executor);
  }
  if (o.pipeline.executor == "slurm") slurm::Client::FromPath();  // exit 2 before any scene when sbatch is missing
  const fs::path pipeline = (o.pipeline.bin_dir.empty() ? ExecutableDir() : o.pipeline.bin_dir) / "carf_pipeline";
  if (!fs::is_regular_file(pipeline)) ThrowInput("carf_pipeline: not found beside carf_batch ({})", pipeline.parent_path().string());
  // A Slurm batch's pipelines only submit and wait; locally, scenes share
  // the cores, so each pipeline's stages get their share of the threads.
  const size_t parallel = o.pipeline.executor == "slurm" ? rows.size() : std::min<size_t>(rows.size(), o.max_parallel);
  if (o.pipeline.executor == "local" && parallel > 1 && !std::getenv("CARF_NUM_THREADS")) {
    cpu_set_t set;
    CPU_ZERO(&set);
    const size_t cpus = ::sched_getaffinity(0, sizeof(set), &set) == 0 ? CPU_COUNT(&set) : 1;
    ::setenv("CARF_NUM_THREADS", std::to_string(std::max<size_t>(1, cpus / parallel)).c_str(), 1);
  }

  std::vector<SceneResult> results(rows.size());
  std::map<int, size_t> running;  // pid -> row
  std::vector<double> started(rows.size(), 0);
  size_t next = 0, finished = 0;
  while (finished < rows.size()) {
    while (running.size() < parallel && next < rows.size()) {
      const fs::path log = o.logs / (rows[next].name + ".log");
      running[StartProcess(pipeline, PipelineArgs(rows[next], o.pipeline), log)] = next;
      started[next] = Now();
      results[next].log = log;
      std::cout << fmt::format("batch: {} started ({} of {}), log {}\n", rows[next].name, next + 1, rows.size(), log.string())
                << std::flush;
      ++next;
    }
    const auto [pid, code] = WaitAnyProcess();
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const size_t i = it->second;
    running.erase(it);
    ++finished;
    results[i].exit_code = code;
    results[i].seconds = Now() - started[i];
    std::cout << fmt::format("batch: {} {} in {:.1f} s ({} of {} done)\n", rows[i].name,
                             code == 0 ? "finished" : fmt::format("failed (exit {}; see its log)", code), results[i].seconds,
                             finished, rows.size())
              << std::flush;
  }

  nlohmann::json scenes = nlohmann::json::array();
  int failed = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    SceneResult described = DescribeScene(rows[i]);
    described.exit_code = results[i].exit_code;
    described.seconds = results[i].seconds;
    described.log = results[i].log;
    results[i] = described;
    failed += described.exit_code != 0;
    nlohmann::json stages = nlohmann::json::object();
    for (const auto& [stage, status] : described.stages) stages[stage] = status;
    scenes.push_back({{"scene", rows[i].name}, {"line", rows[i].line}, {"images", rows[i].images.string()},
                      {"workspace", rows[i].workspace.string()}, {"exit_code", described.exit_code},
                      {"seconds", described.seconds}, {"log", described.log.string()}, {"stages", stages},
                      {"test_miou", described.test_miou ? nlohmann::json(*described.test_miou) : nlohmann::json()}});
  }
  std::cout << "\n" << FormatBatchTable(results);
  const nlohmann::json doc = {{"table", fs::absolute(o.table).string()}, {"executor", o.pipeline.executor},
                              {"finished_at", UtcNowIso8601()}, {"scenes", scenes}};
  WriteFileAtomic(o.json, doc.dump(2) + "\n");
  std::cout << "summary: " << o.json.string() << "\n";
  if (failed > 0) {
    std::cerr << fmt::format("carf_batch: error: {} of {} scenes failed; see their logs in {}\n", failed, rows.size(),
                             o.logs.string());
    return 1;
  }
  return 0;
}

}  // namespace carf::pipelines
