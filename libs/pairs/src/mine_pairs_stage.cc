#include "carf/pairs/mine_pairs_stage.h"

#include <map>
#include <optional>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/log.h"
#include "carf/core/stage.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/pairs/database_covisibility.h"
#include "carf/pairs/model_covisibility.h"
#include "carf/pairs/pairs_io.h"

namespace carf::pairs {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr size_t kMaxNamesInMessage = 5;

// A path as stored in workspace.json: relative to the workspace when inside it.
std::string DisplayPath(const Workspace& ws, const fs::path& path) {
  const fs::path rel = path.lexically_relative(ws.root());
  if (!rel.empty() && *rel.begin() != "..") return rel.generic_string();
  return path.string();
}

struct Source {
  std::optional<fs::path> model_dir;  // empty: database only
  fs::path database;                  // ws/colmap/database.db (may not exist)
};

Source ResolveSource(const Workspace& ws, const fs::path& model_override) {
  Source src;
  src.database = ws.Path(layout::kColmapDatabase);
  if (!model_override.empty()) {
    if (!colmap::IsModelDirectory(model_override)) {
      ThrowInput("--model {}: not a COLMAP sparse model folder (needs cameras, images and points3D, .bin or .txt)",
                 model_override.string());
    }
    src.model_dir = fs::absolute(model_override);
    return src;
  }
  for (const char* candidate : {layout::kUndistortedModel, layout::kSparseModel}) {
    if (colmap::IsModelDirectory(ws.Path(candidate))) {
      src.model_dir = ws.Path(candidate);
      return src;
    }
  }
  if (!fs::is_regular_file(src.database)) {
    ThrowInput("{}: no sparse model ({} or {}) and no {} to mine view pairs from", ws.root().string(),
               layout::kUndistortedModel, layout::kSparseModel, layout::kColmapDatabase);
  }
  return src;
}

std::string ModelFingerprint(const fs::path& dir) {
  const bool binary = colmap::DetectModelFormat(dir) == colmap::ModelFormat::kBinary;
  const char* ext = binary ? ".bin" : ".txt";
  return FingerprintFiles(dir, {fs::path(std::string("cameras") + ext), fs::path(std::string("images") + ext),
                                fs::path(std::string("points3D") + ext)});
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size() && i < kMaxNamesInMessage; ++i) {
    if (i > 0) out += ", ";
    out += names[i];
  }
  if (names.size() > kMaxNamesInMessage) out += fmt::format(", ... ({} more)", names.size() - kMaxNamesInMessage);
  return out;
}

void Warn(MinePairsStageResult* result, std::string message) {
  log::Warn("{}", message);
  result->warnings.push_back(std::move(message));
}

MinePairsStageResult RunInWorkspace(Workspace& ws, const MinePairsStageOptions& options) {
  StageRun run(ws, kPairsStageName);
  MinePairsStageResult result;
  result.pairs_path = ws.Path(layout::kPairsTsv);
  result.unpaired_path = ws.Path(layout::kUnpairedTsv);

  const Source src = ResolveSource(ws, options.model_dir);
  const PairMiningOptions& mining = options.mining;
  json flags = {{"metric", OverlapMetricName(mining.metric)},
                {"min_overlap", mining.min_overlap},
                {"max_partners", mining.max_partners}};
  if (!options.model_dir.empty()) flags["model"] = src.model_dir->string();

  // Inputs: the model's fingerprint, plus the database's when the last run
  // had to fall back to it (so an edited database re-runs the stage).
  json inputs = json::object();
  if (src.model_dir) {
    inputs["model"] = DisplayPath(ws, *src.model_dir);
    inputs["model_fingerprint"] = ModelFingerprint(*src.model_dir);
    const StageRecord previous = ws.Stage(kPairsStageName);
    if (previous.inputs.contains("database_fingerprint") && fs::is_regular_file(src.database)) {
      inputs["database_fingerprint"] = FingerprintFile(src.database);
    }
  } else {
    inputs["database"] = DisplayPath(ws, src.database);
    inputs["database_fingerprint"] = FingerprintFile(src.database);
  }
  if (run.UpToDate(inputs, flags, result.pairs_path, options.force, options.check)) {
    const StageRecord previous = ws.Stage(kPairsStageName);
    result.skipped_up_to_date = true;
    const json& r = previous.results;
    result.num_views = r.value("num_views", size_t{0});
    result.num_pairs = r.value("num_pairs", size_t{0});
    result.source_path = ws.Path(r.value("source_path", std::string()));
    return result;
  }

  // Covisibility graph from the model's tracks, else from the database.
  CovisibilityGraph graph;
  bool use_database = !src.model_dir.has_value();
  if (src.model_dir) {
    log::Debug("reading sparse model {}", src.model_dir->string());
    const colmap::Reconstruction rec = colmap::ReadReconstruction(*src.model_dir);
    if (rec.points3D.empty()) {
      if (!fs::is_regular_file(src.database)) {
        ThrowInput("sparse model {} has no 3D points (points3D is empty) and there is no {} to fall back to",
                   src.model_dir->string(), layout::kColmapDatabase);
      }
      Warn(&result, fmt::format("sparse model {} has no 3D points; using two-view inlier counts from {}",
                                src.model_dir->string(), layout::kColmapDatabase));
      use_database = true;
      inputs["database_fingerprint"] = FingerprintFile(src.database);
    } else {
      result.source = CovisibilitySource::kSparseModel;
      result.source_path = *src.model_dir;
      result.num_points = rec.points3D.size();
      ModelCovisibility cov = ComputeModelCovisibility(rec);
      if (cov.stats.duplicate_observations > 0) {
        log::Info("{} observations repeat an image within a track; counted once",
                  cov.stats.duplicate_observations);
      }
      graph = std::move(cov.graph);
    }
  }
  if (use_database) {
    log::Debug("reading two-view geometries from {}", src.database.string());
    DatabaseCovisibility cov = ComputeDatabaseCovisibility(src.database);
    if (cov.stats.num_views_without_keypoints > 0) {
      Warn(&result, fmt::format("{} of {} database images have no keypoints; their largest inlier count is "
                                "used as the overlap denominator",
                                cov.stats.num_views_without_keypoints, cov.graph.views.size()));
    }
    result.source = CovisibilitySource::kDatabase;
    result.source_path = src.database;
    graph = std::move(cov.graph);
  }
  graph.CheckInvariants();

  const MinedPairs mined = MinePairs(graph, mining);
  result.num_views = graph.views.size();
  result.num_covisible_pairs = mined.num_covisible_pairs;
  result.num_candidate_pairs = mined.num_candidate_pairs;
  result.num_pairs = mined.pairs.size();
  std::map<UnpairedReason, std::vector<std::string>> unpaired_names;
  for (const UnpairedView& u : mined.unpaired) {
    result.unpaired.push_back({graph.views[u.view].name, u.reason, u.best_score});
    unpaired_names[u.reason].push_back(graph.views[u.view].name);
  }
  if (const auto it = unpaired_names.find(UnpairedReason::kNoObservations); it != unpaired_names.end()) {
    Warn(&result, fmt::format("{} of {} views observe no 3D point and get no partner: {}", it->second.size(),
                              result.num_views, JoinNames(it->second)));
  }
  if (result.num_pairs == 0) {
    Warn(&result, fmt::format("no pair reaches --min-overlap {} ({} covisible pairs)", mining.min_overlap,
                              result.num_covisible_pairs));
  }

  // Outputs: staged, then swapped in as one folder.
  fs::create_directories(run.Staged(layout::kPairsDir));
  {
    AtomicOutputFile out(run.Staged(layout::kPairsTsv), /*binary=*/false);
    WritePairsTsv(graph, mined, out.stream());
    out.Commit();
  }
  {
    AtomicOutputFile out(run.Staged(layout::kUnpairedTsv), /*binary=*/false);
    WriteUnpairedTsv(graph, mined, out.stream());
    out.Commit();
  }

  json unpaired_counts = json::object();
  for (const auto& [reason, names] : unpaired_names) unpaired_counts[UnpairedReasonName(reason)] = names.size();
  const json results = {{"source", CovisibilitySourceName(result.source)},
                        {"source_path", DisplayPath(ws, result.source_path)},
                        {"num_views", result.num_views},
                        {"num_points", result.num_points},
                        {"num_covisible_pairs", result.num_covisible_pairs},
                        {"num_candidate_pairs", result.num_candidate_pairs},
                        {"num_pairs", result.num_pairs},
                        {"num_views_without_partner", result.unpaired.size()},
                        {"views_without_partner", unpaired_counts},
                        {"pairs", layout::kPairsTsv},
                        {"unpaired", layout::kUnpairedTsv}};
  result.seconds = run.Commit({layout::kPairsDir}, flags, inputs, results);
  return result;
}

}  // namespace

MinePairsStageResult RunMinePairsStage(const MinePairsStageOptions& options) {
  options.mining.Check();  // bad flags fail before the workspace is touched
  Workspace ws = Workspace::Open(options.workspace, options.check ? Workspace::Mode::kReadOnly : Workspace::Mode::kExisting);
  return RecordingFailure(ws, kPairsStageName, [&] { return RunInWorkspace(ws, options); });
}

std::string FormatMinePairsSummary(const MinePairsStageResult& result, const PairMiningOptions& mining) {
  std::string s;
  if (result.skipped_up_to_date) {
    s += fmt::format("pairs up to date: {} pairs over {} views in {} (use --force to recompute)\n",
                     result.num_pairs, result.num_views, result.pairs_path.string());
    return s;
  }
  s += fmt::format("source          {} {}\n", CovisibilitySourceName(result.source), result.source_path.string());
  s += fmt::format("views           {}", result.num_views);
  if (result.source == CovisibilitySource::kSparseModel) s += fmt::format(" ({} 3D points)", result.num_points);
  s += "\n";
  s += fmt::format("metric          {}, min overlap {}, max partners {}\n", OverlapMetricName(mining.metric),
                   mining.min_overlap, mining.max_partners == 0 ? std::string("no limit")
                                                                : std::to_string(mining.max_partners));
  s += fmt::format("covisible pairs {}, above threshold {}\n", result.num_covisible_pairs,
                   result.num_candidate_pairs);
  s += fmt::format("pairs kept      {}\n", result.num_pairs);
  s += fmt::format("views without a partner: {} of {}\n", result.unpaired.size(), result.num_views);
  constexpr size_t kMaxListed = 20;
  for (size_t i = 0; i < result.unpaired.size() && i < kMaxListed; ++i) {
    const auto& u = result.unpaired[i];
    s += fmt::format("  {}  {}", u.name, UnpairedReasonName(u.reason));
    if (u.best_score > 0.0) s += fmt::format(" (best overlap {:.3f})", u.best_score);
    s += "\n";
  }
  if (result.unpaired.size() > kMaxListed) {
    s += fmt::format("  ... {} more in {}\n", result.unpaired.size() - kMaxListed, result.unpaired_path.string());
  }
  s += fmt::format("wrote           {} ({:.2f} s)\n", result.pairs_path.string(), result.seconds);
  return s;
}

}  // namespace carf::pairs
