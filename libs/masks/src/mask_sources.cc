#include "carf/masks/mask_sources.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/masks/coco_rle.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/workspace_images.h"

namespace carf::masks {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// `referred_by` (a JSON entry that names the file) prefixes its load errors,
// so that a missing or bad mask says which entry asked for it.
MaskCandidate FileCandidate(const fs::path& file, double confidence, const std::string& referred_by = "") {
  MaskCandidate c;
  c.source = file.string();
  c.confidence = confidence;
  c.load = [file, referred_by](int, int, bool* thresholded) {
    try {
      LoadedMask m = ReadMaskFile(file);
      if (thresholded) *thresholded = m.thresholded;
      return std::move(m.mask);
    } catch (const InputError& e) {
      if (referred_by.empty()) throw;
      ThrowInput("{}: {}", referred_by, e.what());
    }
  };
  return c;
}

// An optional integer field (an image's width or height): `fallback` when
// absent, InputError naming `where` when it is not an integer.
int OptionalInt(const json& j, const char* key, int fallback, const std::string& where) {
  if (!j.contains(key)) return fallback;
  const json& v = j[key];
  if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > (1 << 20)) {
    ThrowInput("{}: \"{}\" must be a non-negative integer, got {}", where, key, v.dump());
  }
  return v.get<int>();
}

const Query& RequireQuery(const QuerySet& queries, const std::string& id, const std::string& where) {
  const Query* q = queries.Find(id);
  if (!q) ThrowInput("{}: unknown query id '{}' (not in the queries file)", where, id);
  return *q;
}

double RequireConfidence(const json& v, const std::string& where) {
  if (!v.is_number()) ThrowInput("{}: confidence must be a number", where);
  const double c = v.get<double>();
  if (!std::isfinite(c) || c < 0.0) ThrowInput("{}: confidence must be finite and >= 0, got {}", where, c);
  return c;
}

// ---- png: DIR/<query_id>/<image_stem>.<ext>
MaskSource ReadPng(const fs::path& dir, const QuerySet& queries) {
  MaskSource src;
  if (!fs::is_directory(dir)) ThrowInput("{}: mask folder not found", dir.string());
  std::vector<fs::path> subdirs;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory()) subdirs.push_back(e.path());
    else if (HasImageExtension(e.path())) {
      ThrowInput("{}: mask files must be inside a folder named by the query id (DIR/<query_id>/<image>.png)",
                 e.path().string());
    }
  }
  std::sort(subdirs.begin(), subdirs.end());
  if (subdirs.empty()) ThrowInput("{}: no query folders (expected DIR/<query_id>/<image>.png)", dir.string());
  for (const fs::path& sub : subdirs) {
    const std::string qid = sub.filename().string();
    RequireQuery(queries, qid, sub.string());
    for (const fs::path& rel : ListImageFiles(sub)) {
      MaskEntry e;
      e.query_id = qid;
      e.image = ImageStem(rel.generic_string());
      e.where = (sub / rel).string();
      e.candidates.push_back(FileCandidate(sub / rel, 1.0));
      src.entries.push_back(std::move(e));
    }
  }
  return src;
}

// ---- candidates: DIR/candidates.json
MaskSource ReadCandidates(const fs::path& dir, const QuerySet& queries) {
  MaskSource src;
  const fs::path index = dir / "candidates.json";
  const json j = ReadJsonFile(index);
  const std::string where = index.string();
  if (!j.is_object() || !j.contains("entries") || !j["entries"].is_array()) {
    ThrowInput("{}: expected {{\"format\": \"carf-mask-candidates\", \"entries\": [...]}}", where);
  }
  if (j.contains("format") && j["format"] != "carf-mask-candidates") {
    ThrowInput("{}: format is {}, expected \"carf-mask-candidates\"", where, j["format"].dump());
  }
  size_t n = 0;
  for (const json& e : j["entries"]) {
    const std::string at = fmt::format("{}: entry {}", where, n++);
    if (!e.is_object() || !e.contains("query") || !e["query"].is_string() || !e.contains("image") ||
        !e["image"].is_string() || !e.contains("candidates") || !e["candidates"].is_array()) {
      ThrowInput("{}: needs \"query\", \"image\" (strings) and \"candidates\" (a list)", at);
    }
    MaskEntry entry;
    entry.query_id = e["query"].get<std::string>();
    entry.image = e["image"].get<std::string>();
    entry.where = at;
    entry.vote = true;
    RequireQuery(queries, entry.query_id, at);
    for (const json& c : e["candidates"]) {
      if (!c.is_object() || !c.contains("file") || !c["file"].is_string()) {
        ThrowInput("{}: every candidate needs a \"file\"", at);
      }
      const double conf = c.contains("confidence") ? RequireConfidence(c["confidence"], at) : 1.0;
      entry.candidates.push_back(FileCandidate(dir / c["file"].get<std::string>(), conf, at));
    }
    if (entry.candidates.empty()) ThrowInput("{}: no candidates", at);
    src.entries.push_back(std::move(entry));
  }
  return src;
}

// ---- coco: one JSON file
MaskSource ReadCoco(const fs::path& file, const QuerySet& queries) {
  MaskSource src;
  const std::string where = file.string();
  auto doc = std::make_shared<const json>(ReadJsonFile(file));
  const json* annotations = nullptr;
  struct ImageInfo {
    std::string name;
    int width = 0, height = 0;
  };
  std::map<int64_t, ImageInfo> images;
  std::map<int64_t, std::string> categories;
  if (doc->is_array()) {
    annotations = doc.get();
  } else if (doc->is_object() && doc->contains("annotations") && (*doc)["annotations"].is_array()) {
    annotations = &(*doc)["annotations"];
    if (doc->contains("images")) {
      if (!(*doc)["images"].is_array()) ThrowInput("{}: \"images\" must be a list", where);
      for (const json& im : (*doc)["images"]) {
        if (!im.is_object() || !im.contains("id") || !im["id"].is_number_integer() || !im.contains("file_name") ||
            !im["file_name"].is_string()) {
          ThrowInput("{}: every image needs an integer \"id\" and a \"file_name\"", where);
        }
        ImageInfo info{im["file_name"].get<std::string>(), OptionalInt(im, "width", 0, where),
                       OptionalInt(im, "height", 0, where)};
        images[im["id"].get<int64_t>()] = info;
      }
    }
    if (doc->contains("categories") && (*doc)["categories"].is_array()) {
      for (const json& c : (*doc)["categories"]) {
        if (c.is_object() && c.contains("id") && c["id"].is_number_integer() && c.contains("name") &&
            c["name"].is_string()) {
          categories[c["id"].get<int64_t>()] = c["name"].get<std::string>();
        }
      }
    }
  } else {
    ThrowInput("{}: expected a COCO object with \"annotations\" or a list of annotations", where);
  }
  std::map<std::pair<std::string, std::string>, size_t> entry_index;
  for (size_t i = 0; i < annotations->size(); ++i) {
    const json& a = (*annotations)[i];
    const std::string at = fmt::format("{}: annotation {}", where, i);
    if (!a.is_object()) ThrowInput("{}: not an object", at);
    // Image.
    ImageInfo info;
    if (a.contains("file_name") && a["file_name"].is_string()) {
      info.name = a["file_name"].get<std::string>();
    } else if (a.contains("image") && a["image"].is_string()) {
      info.name = a["image"].get<std::string>();
    } else if (a.contains("image_id") && a["image_id"].is_number_integer()) {
      const auto it = images.find(a["image_id"].get<int64_t>());
      if (it == images.end()) ThrowInput("{}: image_id {} is not in \"images\"", at, a["image_id"].dump());
      info = it->second;
    } else {
      ThrowInput("{}: needs \"image_id\", \"file_name\" or \"image\"", at);
    }
    info.width = OptionalInt(a, "width", info.width, at);
    info.height = OptionalInt(a, "height", info.height, at);
    // Query: an id, or a category whose name is a query id or a query's text.
    std::string qname;
    if (a.contains("query_id") && a["query_id"].is_string()) qname = a["query_id"].get<std::string>();
    else if (a.contains("query") && a["query"].is_string()) qname = a["query"].get<std::string>();
    else if (a.contains("category_id") && a["category_id"].is_number_integer()) {
      const auto it = categories.find(a["category_id"].get<int64_t>());
      if (it == categories.end()) ThrowInput("{}: category_id {} is not in \"categories\"", at, a["category_id"].dump());
      qname = it->second;
    } else {
      ThrowInput("{}: needs \"query_id\", \"query\" or \"category_id\"", at);
    }
    const Query* q = queries.Find(qname);
    if (!q) q = queries.FindByText(qname);
    if (!q) ThrowInput("{}: unknown query '{}' (neither an id nor the text of a query)", at, qname);
    if (!a.contains("segmentation")) ThrowInput("{}: no \"segmentation\"", at);
    const double score = a.contains("score") ? RequireConfidence(a["score"], at) : 1.0;

    MaskCandidate c;
    c.source = at;
    c.confidence = score;
    const int w = info.width, h = info.height;
    c.load = [doc, annotations, i, at, w, h](int dw, int dh, bool*) {
      return DecodeCocoSegmentation((*annotations)[i]["segmentation"], h > 0 ? h : dh, w > 0 ? w : dw, at);
    };
    const auto key = std::make_pair(q->id, ImageStem(info.name));
    auto [it, inserted] = entry_index.emplace(key, src.entries.size());
    if (inserted) {
      MaskEntry e;
      e.query_id = q->id;
      e.image = info.name;
      e.where = at;
      e.vote = false;
      src.entries.push_back(std::move(e));
    }
    MaskEntry& e = src.entries[it->second];
    e.candidates.push_back(std::move(c));
    if (e.candidates.size() > 1) e.vote = true;
  }
  if (src.entries.empty()) ThrowInput("{}: no annotations", where);
  return src;
}

// ---- reflerf: DIR/json/*.json + DIR/gt_mask/
MaskSource ReadRefLerf(const fs::path& dir) {
  MaskSource src;
  const fs::path json_dir = dir / "json";
  const fs::path mask_dir = dir / "gt_mask";
  if (!fs::is_directory(json_dir) || !fs::is_directory(mask_dir)) {
    ThrowInput("{}: a Ref-LERF folder needs json/ and gt_mask/", dir.string());
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(json_dir)) {
    if (e.is_regular_file() && LowerExtension(e.path()) == "json") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) ThrowInput("{}: no frame JSON files", json_dir.string());
  std::vector<Query> queries;
  std::map<std::pair<std::string, std::string>, std::string> ids;  // (category, sentence) -> id
  std::set<std::pair<std::string, std::string>> seen;              // (query id, frame)
  for (const fs::path& file : files) {
    const json j = ReadJsonFile(file);
    const std::string where = file.string();
    const std::string frame = file.stem().string();
    if (!j.is_object() || !j.contains("object") || !j["object"].is_array()) {
      ThrowInput("{}: expected {{\"object\": [{{\"category\", \"segmentation\", \"sentence\"}}, ...]}}", where);
    }
    size_t k = 0;
    for (const json& o : j["object"]) {
      const std::string at = fmt::format("{}: object {}", where, k++);
      if (!o.is_object() || !o.contains("category") || !o["category"].is_string() || !o.contains("segmentation") ||
          !o["segmentation"].is_string() || !o.contains("sentence") || !o["sentence"].is_array()) {
        ThrowInput("{}: needs \"category\", \"segmentation\" (a file in gt_mask/) and \"sentence\" (a list)", at);
      }
      const std::string category = o["category"].get<std::string>();
      const fs::path mask_file = mask_dir / o["segmentation"].get<std::string>();
      for (const json& s : o["sentence"]) {
        if (!s.is_string()) ThrowInput("{}: sentences must be strings", at);
        const std::string text = s.get<std::string>();
        if (!IsValidUtf8(text)) ThrowInput("{}: sentence is not valid UTF-8", at);
        auto [it, inserted] = ids.emplace(std::make_pair(category, text), GeneratedQueryId(queries.size()));
        if (inserted) queries.push_back({it->second, text, category});
        if (!seen.insert({it->second, frame}).second) {
          src.warnings.push_back(fmt::format("{}: sentence \"{}\" repeats in this frame; kept the first", at, text));
          continue;
        }
        MaskEntry e;
        e.query_id = it->second;
        e.image = frame;
        e.where = at;
        e.candidates.push_back(FileCandidate(mask_file, 1.0, at));
        src.entries.push_back(std::move(e));
      }
    }
  }
  if (queries.empty()) ThrowInput("{}: no sentences in any frame", json_dir.string());
  src.queries = QuerySet(std::move(queries));
  return src;
}

}  // namespace

MaskFormat ParseMaskFormat(const std::string& name) {
  if (name == "auto") return MaskFormat::kAuto;
  if (name == "png") return MaskFormat::kPng;
  if (name == "candidates") return MaskFormat::kCandidates;
  if (name == "coco") return MaskFormat::kCoco;
  if (name == "reflerf") return MaskFormat::kRefLerf;
  ThrowInput("--format must be auto, png, candidates, coco or reflerf, got '{}'", name);
}

std::string MaskFormatName(MaskFormat f) {
  switch (f) {
    case MaskFormat::kAuto: return "auto";
    case MaskFormat::kPng: return "png";
    case MaskFormat::kCandidates: return "candidates";
    case MaskFormat::kCoco: return "coco";
    case MaskFormat::kRefLerf: return "reflerf";
  }
  return "?";
}

MaskFormat DetectMaskFormat(const fs::path& path) {
  if (fs::is_regular_file(path)) {
    if (LowerExtension(path) == "json") return MaskFormat::kCoco;
    ThrowInput("{}: a mask file must be a COCO .json; other formats are folders", path.string());
  }
  if (!fs::is_directory(path)) ThrowInput("{}: masks not found", path.string());
  if (fs::is_regular_file(path / "candidates.json")) return MaskFormat::kCandidates;
  if (fs::is_directory(path / "json") && fs::is_directory(path / "gt_mask")) return MaskFormat::kRefLerf;
  return MaskFormat::kPng;
}

MaskSource ReadMaskSource(const fs::path& path, MaskFormat format, const QuerySet* queries) {
  if (format == MaskFormat::kAuto) format = DetectMaskFormat(path);
  if (format == MaskFormat::kRefLerf) {
    if (queries) ThrowInput("--queries is not used with --format reflerf (the queries come from {}/json)", path.string());
  } else if (!queries) {
    ThrowInput("--queries is required with --format {}", MaskFormatName(format));
  }
  MaskSource src;
  switch (format) {
    case MaskFormat::kPng: src = ReadPng(path, *queries); break;
    case MaskFormat::kCandidates: src = ReadCandidates(path, *queries); break;
    case MaskFormat::kCoco:
      if (!fs::is_regular_file(path)) ThrowInput("{}: --format coco needs a .json file", path.string());
      src = ReadCoco(path, *queries);
      break;
    case MaskFormat::kRefLerf: src = ReadRefLerf(path); break;
    case MaskFormat::kAuto: break;
  }
  src.format = format;
  src.path = path;
  return src;
}

}  // namespace carf::masks
