#include "carf/eval/ground_truth.h"

#include <algorithm>
#include <cctype>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/test_split.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/mask_sources.h"
#include "carf/masks/workspace_images.h"

namespace carf::eval {

namespace fs = std::filesystem;
using nlohmann::json;

const char* TruthLayoutName(TruthLayout layout) {
  switch (layout) {
    case TruthLayout::kInstanceMasks: return "instance_masks";
    case TruthLayout::kInstanceLabels: return "instances";
    case TruthLayout::kRefLerf: return "reflerf";
    case TruthLayout::kLerfOvs: return "lerf_ovs";
    case TruthLayout::kQueryFolders: return "query_folders";
  }
  return "?";
}

namespace {

std::function<masks::MaskImage(int, int)> FileLoader(const fs::path& path) {
  return [path](int, int) { return masks::ReadMaskFile(path).mask; };
}

std::vector<fs::path> JsonFrames(const fs::path& dir) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.rfind("frame_", 0) == 0 && LowerExtension(e.path()) == "json") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// LERF-OVS frames: DIR/label/<scene>/, DIR/<scene>/ or DIR itself; several
// scenes are ambiguous (the user names one).
std::vector<fs::path> FindLerfOvsFrames(const fs::path& dir) {
  std::vector<fs::path> frames = JsonFrames(dir);
  if (!frames.empty()) return frames;
  for (const fs::path& root : {dir / "label", dir}) {
    if (!fs::is_directory(root)) continue;
    std::vector<fs::path> scenes;
    for (const auto& e : fs::directory_iterator(root)) {
      if (e.is_directory() && !JsonFrames(e.path()).empty()) scenes.push_back(e.path());
    }
    std::sort(scenes.begin(), scenes.end());
    if (scenes.size() > 1) {
      ThrowInput("{} holds the LERF-OVS labels of several scenes ({}, ...); give --ground-truth {}", root.string(),
                 scenes[0].filename().string(), (scenes[0]).string());
    }
    if (scenes.size() == 1) return JsonFrames(scenes[0]);
  }
  return {};
}

bool HasImageFiles(const fs::path& dir) { return fs::is_directory(dir) && !ListImageFiles(dir).empty(); }

}  // namespace

struct TruthReaders {
  static void InstanceMasks(GroundTruth& gt, const masks::QuerySet& queries) {
    for (const masks::Query& q : queries.queries()) {
      if (!q.object) {
        gt.warnings_.push_back(fmt::format("query {} has no object column; instance masks cannot score it", q.id));
        continue;
      }
      const fs::path folder = gt.dir_ / "instance_masks" / *q.object;
      if (!fs::is_directory(folder)) {
        gt.warnings_.push_back(fmt::format("query {}: no {}", q.id, folder.string()));
        continue;
      }
      for (const fs::path& name : ListImageFiles(folder)) {
        const fs::path f = folder / name;
        gt.Add(q.id, name.string(), {f.string(), FileLoader(f)});
      }
    }
  }

  static void InstanceLabels(GroundTruth& gt, const masks::QuerySet& queries) {
    std::map<std::string, int> label_of;  // object id -> label
    if (fs::is_regular_file(gt.dir_ / "scene.json")) {
      const json scene = ReadJsonFile(gt.dir_ / "scene.json");
      for (const json& o : scene.value("objects", json::array())) {
        if (o.contains("id") && o["id"].is_string() && o.contains("label") && o["label"].is_number_integer()) {
          label_of[o["id"].get<std::string>()] = o["label"].get<int>();
        }
      }
    }
    std::vector<fs::path> files;
    for (const fs::path& name : ListImageFiles(gt.dir_ / "instances")) files.push_back(gt.dir_ / "instances" / name);
    for (const masks::Query& q : queries.queries()) {
      int label = -1;
      if (q.object && label_of.count(*q.object)) label = label_of[*q.object];
      else if (q.object && !q.object->empty() && std::all_of(q.object->begin(), q.object->end(), ::isdigit)) label = std::stoi(*q.object);
      if (label <= 0) {
        gt.warnings_.push_back(fmt::format("query {}: its object has no label in {} (scene.json objects[].label, or a numeric object id)",
                                           q.id, (gt.dir_ / "instances").string()));
        continue;
      }
      for (const fs::path& f : files) {
        gt.Add(q.id, f.lexically_relative(gt.dir_ / "instances").string(), {f.string(), [f, label](int, int) {
                                               const cv::Mat m = cv::imread(f.string(), cv::IMREAD_UNCHANGED);
                                               if (m.empty() || m.channels() != 1) ThrowInput("{}: not a single-channel label image", f.string());
                                               cv::Mat labels;
                                               m.convertTo(labels, CV_32S);
                                               masks::MaskImage out(m.cols, m.rows);
                                               for (int y = 0; y < m.rows; ++y) {
                                                 for (int x = 0; x < m.cols; ++x) out.at(x, y) = labels.at<int>(y, x) == label ? 255 : 0;
                                               }
                                               return out;
                                             }});
      }
    }
  }

  static void RefLerf(GroundTruth& gt, const masks::QuerySet& queries) {
    masks::MaskSource src = masks::ReadMaskSource(gt.dir_, masks::MaskFormat::kRefLerf, nullptr);
    std::set<std::string> unknown;
    for (masks::MaskEntry& e : src.entries) {
      const std::string& text = src.queries->Find(e.query_id)->text;
      const masks::Query* q = queries.FindByText(text);
      if (!q) {
        if (unknown.insert(text).second) gt.warnings_.push_back(fmt::format("{}: \"{}\" is not a query of the field; skipped", e.where, text));
        continue;
      }
      auto load = e.candidates.front().load;
      gt.Add(q->id, e.image, {e.candidates.front().source, [load](int w, int h) {
                                bool thresholded = false;
                                return load(w, h, &thresholded);
                              }});
    }
  }

  static void LerfOvs(GroundTruth& gt, const masks::QuerySet& queries, const std::vector<fs::path>& frames) {
    std::set<std::string> unknown;
    for (const fs::path& file : frames) {
      const json j = ReadJsonFile(file);
      const json info = j.value("info", json::object());
      if (!info.contains("name") || !info["name"].is_string() || !j.contains("objects") || !j["objects"].is_array()) {
        ThrowInput("{}: expected {{\"info\": {{\"name\", \"width\", \"height\"}}, \"objects\": [{{\"category\", \"segmentation\"}}]}}",
                   file.string());
      }
      const int w = info.value("width", 0), h = info.value("height", 0);
      std::map<std::string, std::vector<std::vector<cv::Point>>> polygons;  // category -> polygons
      for (const json& o : j["objects"]) {
        if (!o.contains("category") || !o["category"].is_string() || !o.contains("segmentation") || !o["segmentation"].is_array()) {
          ThrowInput("{}: every object needs \"category\" and \"segmentation\" ([[x, y], ...])", file.string());
        }
        std::vector<cv::Point> poly;
        for (const json& p : o["segmentation"]) {
          if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
            ThrowInput("{}: segmentation points must be [x, y]", file.string());
          }
          poly.emplace_back(static_cast<int>(std::lround(p[0].get<double>())), static_cast<int>(std::lround(p[1].get<double>())));
        }
        polygons[masks::FoldQueryText(o["category"].get<std::string>())].push_back(std::move(poly));
      }
      for (auto& [category, polys] : polygons) {
        std::vector<const masks::Query*> matched;
        for (const masks::Query& q : queries.queries()) {
          if (masks::FoldQueryText(q.text) == category || (q.object && masks::FoldQueryText(*q.object) == category)) matched.push_back(&q);
        }
        if (matched.empty()) {
          if (unknown.insert(category).second) gt.warnings_.push_back(fmt::format("{}: category \"{}\" is no query of the field; skipped", file.string(), category));
          continue;
        }
        const auto shared = std::make_shared<std::vector<std::vector<cv::Point>>>(polys);
        for (const masks::Query* q : matched) {
          gt.Add(q->id, info["name"].get<std::string>(), {file.string(), [shared, w, h](int dw, int dh) {
                                                              const int W = w > 0 ? w : dw, H = h > 0 ? h : dh;
                                                              cv::Mat m(H, W, CV_8UC1, cv::Scalar(0));
                                                              cv::fillPoly(m, *shared, cv::Scalar(255));
                                                              masks::MaskImage out(W, H);
                                                              for (int y = 0; y < H; ++y) std::copy_n(m.ptr<uint8_t>(y), W, &out.pixels[static_cast<size_t>(y) * W]);
                                                              return out;
                                                            }});
        }
      }
    }
  }

  static void QueryFolders(GroundTruth& gt, const masks::QuerySet& queries) {
    for (const auto& e : fs::directory_iterator(gt.dir_)) {
      if (!e.is_directory()) continue;
      const std::string id = e.path().filename().string();
      if (!HasImageFiles(e.path())) continue;
      if (!queries.Find(id)) {
        gt.warnings_.push_back(fmt::format("{}: {} is not a query of the field; skipped", e.path().string(), id));
        continue;
      }
      for (const fs::path& name : ListImageFiles(e.path())) {
        const fs::path f = e.path() / name;
        gt.Add(id, name.string(), {f.string(), FileLoader(f)});
      }
    }
  }
};

void GroundTruth::Add(const std::string& query_id, const std::string& image, Entry entry) {
  entries_.emplace(std::make_pair(query_id, masks::ImageStem(image)), std::move(entry));
}

GroundTruth GroundTruth::Open(const fs::path& dir, const masks::QuerySet& queries) {
  if (!fs::is_directory(dir)) ThrowInput("--ground-truth {}: not a folder", dir.string());
  GroundTruth gt;
  gt.dir_ = dir;
  if (fs::is_regular_file(dir / "test_views.txt")) gt.test_views_ = ReadViewList(dir / "test_views.txt");
  std::vector<fs::path> ovs;
  if (fs::is_directory(dir / "instance_masks")) {
    gt.layout_ = TruthLayout::kInstanceMasks;
    TruthReaders::InstanceMasks(gt, queries);
  } else if (HasImageFiles(dir / "instances")) {
    gt.layout_ = TruthLayout::kInstanceLabels;
    TruthReaders::InstanceLabels(gt, queries);
  } else if (fs::is_directory(dir / "json") && fs::is_directory(dir / "gt_mask")) {
    gt.layout_ = TruthLayout::kRefLerf;
    TruthReaders::RefLerf(gt, queries);
  } else if (!(ovs = FindLerfOvsFrames(dir)).empty()) {
    gt.layout_ = TruthLayout::kLerfOvs;
    TruthReaders::LerfOvs(gt, queries, ovs);
  } else {
    gt.layout_ = TruthLayout::kQueryFolders;
    TruthReaders::QueryFolders(gt, queries);
    if (gt.entries_.empty() && gt.warnings_.empty()) {
      ThrowInput("--ground-truth {}: no known layout; expected instance_masks/<object>/, instances/, json/ + gt_mask/ "
                 "(Ref-LERF), label/<scene>/frame_*.json (LERF-OVS) or one folder of masks per query id ({}/...)",
                 dir.string(), queries.empty() ? "q000" : queries.queries().front().id);
    }
  }
  if (gt.entries_.empty()) {
    ThrowInput("--ground-truth {} ({} layout): no mask for any query of the field{}", dir.string(), TruthLayoutName(gt.layout_),
               gt.warnings_.empty() ? "" : " (" + gt.warnings_.front() + ")");
  }
  return gt;
}

bool GroundTruth::HasQuery(const std::string& query_id) const {
  const auto it = entries_.lower_bound({query_id, ""});
  return it != entries_.end() && it->first.first == query_id;
}

std::optional<masks::MaskImage> GroundTruth::Mask(const std::string& query_id, const std::string& image, int width,
                                                  int height) const {
  const auto it = entries_.find({query_id, masks::ImageStem(image)});
  if (it == entries_.end()) return std::nullopt;
  masks::MaskImage m = it->second.load(width, height);
  if (m.width != width || m.height != height) {
    ThrowInput("{}: ground truth is {}x{} but the image {} is {}x{}", it->second.source, m.width, m.height, image, width, height);
  }
  return m;
}

std::optional<masks::MaskImage> WarpedTruth(const GroundTruth& gt, const masks::WorkspaceImages& images,
                                            const std::string& query_id, const std::string& image) {
  const masks::WorkspaceImage* wi = images.Find(image);
  if (!wi) ThrowInput("{} is not an image of the workspace", image);
  std::optional<masks::MaskImage> m = gt.Mask(query_id, image, wi->original.width, wi->original.height);
  if (!m) return std::nullopt;
  return images.Warp(*wi).Apply(*m);
}

}  // namespace carf::eval
