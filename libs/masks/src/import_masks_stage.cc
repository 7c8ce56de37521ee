#include "carf/masks/import_masks_stage.h"

#include <map>
#include <optional>
#include <algorithm>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "carf/core/log.h"
#include "carf/core/thread_pool.h"
#include "carf/core/stage.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/workspace_images.h"

namespace carf::masks {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr size_t kMaxWarningsLogged = 20;

// Masks of photos that SfM did not register have no camera to train with:
// they are dropped with one warning, not refused, since a partial
// registration is common. A name that is not even one of the workspace's
// photos (ws/images/, by name or stem) stays an error of the input.
void DropUnregisteredEntries(const Workspace& ws, const WorkspaceImages& images, MaskSource* source,
                             ImportMasksResult* result) {
  std::set<std::string> photos;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(ws.Path("images"), ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file()) continue;
    const fs::path rel = fs::relative(it->path(), ws.Path("images"));
    photos.insert(rel.generic_string());
    photos.insert((rel.parent_path() / rel.stem()).generic_string());
  }
  std::vector<std::string> dropped;
  auto& entries = source->entries;
  entries.erase(std::remove_if(entries.begin(), entries.end(),
                               [&](const MaskEntry& e) {
                                 if (images.Find(e.image) || !photos.count(e.image)) return false;
                                 dropped.push_back(e.image);
                                 return true;
                               }),
                entries.end());
  result->num_unregistered = dropped.size();
  if (dropped.empty()) return;
  std::sort(dropped.begin(), dropped.end());
  dropped.erase(std::unique(dropped.begin(), dropped.end()), dropped.end());
  std::string sample;
  for (size_t i = 0; i < std::min<size_t>(dropped.size(), 4); ++i) sample += (i ? ", " : "") + dropped[i];
  if (dropped.size() > 4) sample += fmt::format(", ... ({} more)", dropped.size() - 4);
  result->warnings.push_back(fmt::format("{} masks name {} photos that SfM did not register ({}): skipped",
                                         result->num_unregistered, dropped.size(), sample));
}

enum class Outcome { kWritten, kEmptyKept, kEmptySkipped, kNoCandidate };

struct EntryResult {
  Outcome outcome = Outcome::kWritten;
  std::vector<std::string> warnings;
  json record;  // manifest entry
  double area_fraction = 0.0;
  bool warped = false, resized = false, thresholded = false;
  // The first failure of this entry; rethrown in input order.
  std::optional<std::string> input_error;
  std::exception_ptr other_error;
};

std::string InputsFingerprint(const fs::path& path) {
  if (fs::is_regular_file(path)) return FingerprintFile(path);
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(path)) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), path));
  }
  std::sort(files.begin(), files.end());
  return FingerprintFiles(path, files);
}

std::string ModelFingerprint(const fs::path& dir) {
  const bool binary = colmap::DetectModelFormat(dir) == colmap::ModelFormat::kBinary;
  const std::string ext = binary ? ".bin" : ".txt";
  return FingerprintFiles(dir, {"cameras" + ext, "images" + ext});
}

// Brings one loaded candidate into the undistorted frame of `image`.
MaskImage ToUndistortedFrame(MaskImage mask, const WorkspaceImage& image, const WorkspaceImages& images,
                             const std::string& source, bool resize, EntryResult* r) {
  const int ow = static_cast<int>(image.original.width), oh = static_cast<int>(image.original.height);
  const int uw = static_cast<int>(image.undistorted.width), uh = static_cast<int>(image.undistorted.height);
  if (mask.width != ow || mask.height != oh) {
    if (mask.width == uw && mask.height == uh) return mask;  // already in the training frame
    if (!resize) {
      ThrowInput("{}: mask is {}x{} but image {} is {}x{} (original) or {}x{} (undistorted); use --resize to "
                 "resample it",
                 source, mask.width, mask.height, image.name, ow, oh, uw, uh);
    }
    r->warnings.push_back(fmt::format("{}: resized from {}x{} to {}x{} (nearest neighbour)", source, mask.width,
                                      mask.height, ow, oh));
    r->resized = true;
    mask = ResizeNearest(mask, ow, oh);
  }
  const FrameWarp& warp = images.Warp(image);
  if (warp.identity()) return mask;
  r->warped = true;
  return warp.Apply(mask);
}

void ProcessEntry(const MaskEntry& entry, const WorkspaceImage& image, const WorkspaceImages& images,
                  const ImportMasksOptions& options, const fs::path& out_file, const std::string& out_rel,
                  EntryResult* r) {
  std::vector<MaskImage> masks;
  std::vector<double> confidences;
  for (const MaskCandidate& c : entry.candidates) {
    bool thresholded = false;
    MaskImage m = c.load(static_cast<int>(image.original.width), static_cast<int>(image.original.height),
                         &thresholded);
    if (thresholded) {
      r->thresholded = true;
      r->warnings.push_back(
          fmt::format("{}: lossy mask with intermediate values (compression artefacts); thresholded at 128", c.source));
    }
    masks.push_back(ToUndistortedFrame(std::move(m), image, images, c.source, options.resize, r));
    confidences.push_back(c.confidence);
  }
  int chosen = 0;
  double confidence = confidences[0];
  json scores = json::array();
  if (entry.vote) {
    std::vector<const MaskImage*> ptrs;
    for (const MaskImage& m : masks) ptrs.push_back(&m);
    const VotingResult v = VoteCandidates(ptrs, confidences, options.voting);
    for (size_t i = 0; i < v.scores.size(); ++i) {
      scores.push_back(v.dropped[i] ? json(nullptr) : json(v.scores[i]));
    }
    chosen = v.chosen;
    confidence = v.score;
  }
  r->record = {{"query", entry.query_id}, {"image", image.name}, {"source", entry.where}};
  if (chosen < 0) {
    r->outcome = Outcome::kNoCandidate;
    r->warnings.push_back(fmt::format("{}: every candidate is empty or covers more than {:.0f}% of the image; no mask "
                                      "for query {} in {}",
                                      entry.where, 100 * options.voting.max_area_fraction, entry.query_id, image.name));
    return;
  }
  const MaskImage& mask = masks[static_cast<size_t>(chosen)];
  const size_t area = MaskArea(mask);
  if (area == 0) {
    if (!options.keep_empty) {
      r->outcome = Outcome::kEmptySkipped;
      r->warnings.push_back(fmt::format("{}: empty mask for query {} in {}; skipped (--keep-empty stores it as \"no "
                                        "object in view\")",
                                        entry.candidates[static_cast<size_t>(chosen)].source, entry.query_id,
                                        image.name));
      return;
    }
    r->outcome = Outcome::kEmptyKept;
  }
  WriteMaskPng(mask, out_file);
  r->area_fraction = MaskAreaFraction(mask);
  r->record["file"] = out_rel;
  r->record["mask_source"] = entry.candidates[static_cast<size_t>(chosen)].source;
  r->record["confidence"] = confidence;
  r->record["empty"] = area == 0;
  r->record["area_px"] = area;
  r->record["area_fraction"] = r->area_fraction;
  r->record["frame"] = r->warped ? "original (warped)" : "undistorted";
  r->record["resized"] = r->resized;
  r->record["thresholded"] = r->thresholded;
  if (entry.vote) {
    r->record["num_candidates"] = entry.candidates.size();
    r->record["chosen_candidate"] = chosen;
    r->record["candidate_confidence"] = confidences[static_cast<size_t>(chosen)];
    r->record["candidate_scores"] = scores;
  }
}

}  // namespace

void ImportMasksOptions::Check() const {
  voting.Check();
  if (workspace.empty()) ThrowInput("--workspace is required");
  if (masks.empty()) ThrowInput("--masks is required");
}

namespace {

// Every entry's workspace image, resolved serially so that the first bad
// name in input order is the one reported.
std::vector<const WorkspaceImage*> ResolveTargets(const MaskSource& source, const WorkspaceImages& images) {
  std::vector<const WorkspaceImage*> targets(source.entries.size(), nullptr);
  std::map<std::pair<std::string, std::string>, size_t> seen;
  for (size_t i = 0; i < source.entries.size(); ++i) {
    const MaskEntry& e = source.entries[i];
    const WorkspaceImage* im = images.Find(e.image);
    if (!im) {
      ThrowInput("{}: image '{}' is not a registered image of the workspace (images: {})", e.where, e.image,
                 images.SampleNames());
    }
    const auto [it, inserted] = seen.emplace(std::make_pair(e.query_id, im->name), i);
    if (!inserted) {
      ThrowInput("{}: a second mask for query {} and image {} (first: {})", e.where, e.query_id, im->name,
                 source.entries[it->second].where);
    }
    targets[i] = im;
  }
  return targets;
}

// Every entry decoded, checked and written into the staged masks/, one task
// per entry (each writes only its own file and result slot); the first
// error in entry order is rethrown.
std::vector<EntryResult> ProcessEntries(const MaskSource& source, const std::vector<const WorkspaceImage*>& targets,
                                        const WorkspaceImages& images, const ImportMasksOptions& options,
                                        const Workspace::Staging& staging) {
  std::vector<std::string> out_rel(source.entries.size());
  for (size_t i = 0; i < source.entries.size(); ++i) {
    out_rel[i] = (fs::path(source.entries[i].query_id) / (targets[i]->stem + ".png")).generic_string();
    fs::create_directories(staging.Path(fs::path("masks") / out_rel[i]).parent_path());
  }
  fs::create_directories(staging.Path(layout::kMasksDir));
  std::vector<EntryResult> results(source.entries.size());
  ThreadPool::Global().ParallelFor(0, static_cast<std::ptrdiff_t>(source.entries.size()), [&](std::ptrdiff_t i) {
    EntryResult& r = results[static_cast<size_t>(i)];
    try {
      ProcessEntry(source.entries[static_cast<size_t>(i)], *targets[static_cast<size_t>(i)], images, options,
                   staging.Path(fs::path("masks") / out_rel[static_cast<size_t>(i)]), out_rel[static_cast<size_t>(i)], &r);
    } catch (const InputError& e) {
      r.input_error = e.what();
    } catch (...) {
      r.other_error = std::current_exception();
    }
  });
  for (const EntryResult& r : results) {
    if (r.input_error) throw InputError(*r.input_error);
    if (r.other_error) std::rethrow_exception(r.other_error);
  }
  return results;
}

// The counts of the written masks into *result, their records into
// *masks_json, and the manifest's per-query coverage.
json Tally(const MaskSource& source, const std::vector<const WorkspaceImage*>& targets,
           const std::vector<EntryResult>& results, const QuerySet& queries, const WorkspaceImages& images,
           json* masks_json, ImportMasksResult* out) {
  ImportMasksResult& result = *out;
  for (const std::string& w : source.warnings) result.warnings.push_back(w);
  std::map<std::string, QueryCoverage> coverage;
  std::map<std::string, std::set<std::string>> views_with_mask;
  for (const Query& q : queries.queries()) {
    coverage[q.id].id = q.id;
    coverage[q.id].text = q.text;
  }
  for (size_t i = 0; i < results.size(); ++i) {
    const EntryResult& r = results[i];
    QueryCoverage& c = coverage[source.entries[i].query_id];
    c.num_warnings += r.warnings.size();
    for (const std::string& w : r.warnings) result.warnings.push_back(w);
    switch (r.outcome) {
      case Outcome::kEmptySkipped: ++result.num_empty_skipped; continue;
      case Outcome::kNoCandidate: ++result.num_no_candidate; continue;
      case Outcome::kEmptyKept: ++result.num_empty_kept; ++c.num_empty; break;
      case Outcome::kWritten: break;
    }
    ++result.num_masks;
    result.num_warped += r.warped;
    result.num_resized += r.resized;
    result.num_thresholded += r.thresholded;
    ++c.num_views;
    c.mean_area_fraction += r.area_fraction;
    views_with_mask[c.id].insert(targets[i]->name);
    masks_json->push_back(r.record);
  }
  json per_query = json::object();
  for (const Query& q : queries.queries()) {
    QueryCoverage& c = coverage[q.id];
    if (c.num_views > 0) c.mean_area_fraction /= static_cast<double>(c.num_views);
    for (const WorkspaceImage& im : images.images()) {
      if (!views_with_mask[q.id].count(im.name)) c.views_without_mask.push_back(im.name);
    }
    if (c.num_views == 0) {
      result.warnings.push_back(fmt::format("query {} (\"{}\") has no mask in any view", q.id, q.text));
      ++c.num_warnings;
    }
    per_query[q.id] = {{"text", q.text},
                       {"num_views", c.num_views},
                       {"coverage", static_cast<double>(c.num_views) / static_cast<double>(result.num_images)},
                       {"num_empty", c.num_empty},
                       {"mean_area_fraction", c.mean_area_fraction},
                       {"num_warnings", c.num_warnings},
                       {"views_without_mask", c.views_without_mask}};
    result.queries.push_back(c);
  }
  return per_query;
}

// The stage's work once its inputs are read: decide, import into staging, commit.
ImportMasksResult ImportIntoWorkspace(Workspace& ws, const ImportMasksOptions& options, MaskFormat format,
                                      MaskSource& source, const QuerySet& queries, ImportMasksResult result) {
  StageRun run(ws, kMasksStageName);
  const WorkspaceImages images = WorkspaceImages::Load(ws.root());
  result.num_images = images.images().size();

  json flags = {{"format", MaskFormatName(format)},
                {"max_area_fraction", options.voting.max_area_fraction},
                {"resize", options.resize},
                {"keep_empty", options.keep_empty}};
  json inputs = {{"masks", fs::absolute(options.masks).lexically_normal().string()},
                 {"masks_fingerprint", InputsFingerprint(options.masks)},
                 {"undistorted_model", ModelFingerprint(ws.Path(layout::kUndistortedModel))}};
  if (!options.queries_file.empty()) inputs["queries_fingerprint"] = FingerprintFile(options.queries_file);
  if (run.UpToDate(inputs, flags, ws.Path(layout::kMasksManifest), options.force, options.check)) {
    result.skipped_up_to_date = true;
    const StageRecord prev = ws.Stage(kMasksStageName);
    result.num_masks = prev.results.value("num_masks", size_t{0});
    result.num_entries = prev.results.value("num_entries", size_t{0});
    return result;
  }

  DropUnregisteredEntries(ws, images, &source, &result);

  const std::vector<const WorkspaceImage*> targets = ResolveTargets(source, images);
  result.num_entries = source.entries.size();
  for (const WorkspaceImage* im : targets) images.Warp(*im);  // build the warp maps once, serially

  const Workspace::Staging& staging = run.Staging();
  const std::vector<EntryResult> results = ProcessEntries(source, targets, images, options, staging);

  // Statistics and manifest.
  json masks_json = json::array();
  const json per_query = Tally(source, targets, results, queries, images, &masks_json, &result);
  for (size_t i = 0; i < result.warnings.size(); ++i) {
    if (i < kMaxWarningsLogged) log::Warn("{}", result.warnings[i]);
  }
  if (result.warnings.size() > kMaxWarningsLogged) {
    log::Warn("... {} more warnings (all in masks/manifest.json)", result.warnings.size() - kMaxWarningsLogged);
  }
  const json manifest = {{"format", "carf-masks"},
                         {"version", 1},
                         {"source", fs::absolute(options.masks).lexically_normal().string()},
                         {"source_format", MaskFormatName(format)},
                         {"options", flags},
                         {"num_images", result.num_images},
                         {"masks", masks_json},
                         {"queries", per_query},
                         {"warnings", result.warnings}};
  WriteFileAtomic(staging.Path(layout::kMasksManifest), manifest.dump(2) + "\n");
  WriteFileAtomic(staging.Path(layout::kQueriesJson), queries.ToJson().dump(2) + "\n");

  const json record = {{"format", MaskFormatName(format)},   {"num_entries", result.num_entries},
                        {"num_masks", result.num_masks},        {"num_empty_kept", result.num_empty_kept},
                        {"num_empty_skipped", result.num_empty_skipped}, {"num_no_candidate", result.num_no_candidate},
                        {"num_unregistered", result.num_unregistered},
                        {"num_warped", result.num_warped},      {"num_resized", result.num_resized},
                        {"num_thresholded", result.num_thresholded}, {"num_queries", queries.size()},
                        {"num_warnings", result.warnings.size()}};
  result.seconds = run.Commit({layout::kMasksDir, layout::kQueriesJson}, flags, inputs, record);
  return result;
}

}  // namespace

ImportMasksResult RunImportMasksStage(const ImportMasksOptions& options) {
  options.Check();
  ImportMasksResult result;

  // Inputs first: queries and the structure of the mask source.
  std::optional<QuerySet> given_queries;
  if (!options.queries_file.empty()) given_queries = ReadQueriesFile(options.queries_file);
  const MaskFormat format =
      options.format == MaskFormat::kAuto ? DetectMaskFormat(options.masks) : options.format;
  MaskSource source = ReadMaskSource(options.masks, format, given_queries ? &*given_queries : nullptr);
  const QuerySet queries = source.queries ? *source.queries : *given_queries;
  result.format = format;

  Workspace ws = Workspace::Open(options.workspace, options.check ? Workspace::Mode::kReadOnly : Workspace::Mode::kExisting);
  return RecordingFailure(ws, kMasksStageName,
                          [&] { return ImportIntoWorkspace(ws, options, format, source, queries, std::move(result)); });
}

std::string FormatImportMasksSummary(const ImportMasksResult& r) {
  if (r.skipped_up_to_date) {
    return fmt::format("masks (up to date): {} masks from {} entries\n", r.num_masks, r.num_entries);
  }
  std::string out = fmt::format("masks ({}): {} masks written from {} entries over {} images", MaskFormatName(r.format),
                                r.num_masks, r.num_entries, r.num_images);
  out += fmt::format("; {} warped from the original frame, {} resized, {} thresholded, {} empty kept, {} empty "
                     "skipped, {} without a candidate under the area cap\n",
                     r.num_warped, r.num_resized, r.num_thresholded, r.num_empty_kept, r.num_empty_skipped,
                     r.num_no_candidate);
  out += fmt::format("{:<12} {:>6} {:>10} {:>9}  {}\n", "query", "views", "mean area", "warnings", "text");
  for (const QueryCoverage& q : r.queries) {
    std::string text = q.text.size() > 48 ? q.text.substr(0, 45) + "..." : q.text;
    out += fmt::format("{:<12} {:>6} {:>9.2f}% {:>9}  {}\n", q.id, q.num_views, 100.0 * q.mean_area_fraction,
                       q.num_warnings, text);
  }
  return out;
}

}  // namespace carf::masks
