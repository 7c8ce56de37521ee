#include "carf/refer/training_data.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/log.h"
#include "carf/core/workspace.h"
#include "carf/core/workspace_layout.h"
#include "carf/fitting/training_views.h"
#include "carf/masks/queries.h"
#include "carf/pairs/pairs_io.h"
#include "carf/splat/ply_io.h"
#include "carf/text/embedding_cache.h"
#include "carf/text/text_encoder.h"

namespace carf::refer {

namespace {

using nlohmann::json;

void Require(const Workspace& ws, const char* relative, const char* what, const char* stage) {
  if (!fs::exists(ws.Path(relative))) {
    ThrowInput("{}: no {} ({}); run {} first", ws.root().string(), what, relative, stage);
  }
}

// A mask file at the view's training size, 0..255.
std::vector<uint8_t> LoadMask(const fs::path& path, int source_w, int source_h, int w, int h) {
  cv::Mat m = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
  if (m.empty()) ThrowInput("{}: not a readable mask image", path.string());
  if (m.cols != source_w || m.rows != source_h) {
    ThrowInput("{}: mask is {}x{} but its undistorted image is {}x{} (re-run carf_import_masks)", path.string(),
               m.cols, m.rows, source_w, source_h);
  }
  if (m.cols != w || m.rows != h) {
    cv::Mat r;
    cv::resize(m, r, cv::Size(w, h), 0, 0, cv::INTER_AREA);  // a soft target at the coarser resolution
    m = r;
  }
  std::vector<uint8_t> out(static_cast<size_t>(w) * static_cast<size_t>(h));
  for (int y = 0; y < h; ++y) std::copy(m.ptr<uint8_t>(y), m.ptr<uint8_t>(y) + w, out.begin() + static_cast<std::ptrdiff_t>(y) * w);
  return out;
}

}  // namespace

std::vector<std::string> WorkspaceImageNames(const Workspace& ws) {
  const fs::path model = ws.Path(layout::kUndistortedModel);
  if (!colmap::IsModelDirectory(model)) {
    ThrowInput("{}: no undistorted sparse model ({}); run carf_sfm first", ws.root().string(), layout::kUndistortedModel);
  }
  const colmap::Reconstruction rec = colmap::ReadReconstruction(model);
  std::vector<std::string> names;
  for (const auto& [id, image] : rec.images) names.push_back(image.name);
  std::sort(names.begin(), names.end());
  return names;
}

PositionNormalisation NormalisationOf(const splat::GaussianSet& g) {
  PositionNormalisation n;
  const size_t count = g.size();
  if (count == 0) return n;
  float half = 0;
  for (int a = 0; a < 3; ++a) {
    std::vector<float> v(count);
    for (size_t i = 0; i < count; ++i) v[i] = g.means[i * 3 + static_cast<size_t>(a)];
    const size_t lo = count / 100, hi = count - 1 - count / 100;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(lo), v.end());
    const float vlo = v[lo];
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(hi), v.end());
    const float vhi = v[hi];
    n.center[static_cast<size_t>(a)] = 0.5f * (vlo + vhi);
    half = std::max(half, 0.5f * (vhi - vlo));
  }
  n.scale = half > 1e-6f ? half : 1.0f;
  return n;
}

Mat<float> NormalisedPositions(const splat::GaussianSet& g, const PositionNormalisation& n) {
  Mat<float> p(static_cast<Eigen::Index>(g.size()), 3);
  for (size_t i = 0; i < g.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      p(static_cast<Eigen::Index>(i), a) = (g.means[i * 3 + static_cast<size_t>(a)] - n.center[static_cast<size_t>(a)]) / n.scale;
    }
  }
  return p;
}

RowVec<float> StandardisedCamera(const CameraStats& stats, const splat::RasterCamera& camera) {
  const CameraDescriptor c = stats.Standardise(DescribeCamera(camera));
  RowVec<float> r(kCameraDescriptorSize);
  for (int k = 0; k < kCameraDescriptorSize; ++k) r[k] = static_cast<float>(c[static_cast<size_t>(k)]);
  return r;
}

Mat<float> WordStates(const text::TextEncoder& encoder, const fs::path& cache_dir, const std::string& text) {
  const text::TextEmbedding e = cache_dir.empty()
                                    ? encoder.Encode(text)
                                    : text::EncodeWithCache(encoder, text::EmbeddingCache(cache_dir), text);
  if (e.num_tokens() <= 2) ThrowInput("query '{}' has no word the text model knows", text);
  return e.WordStates();
}

TrainingData LoadTrainingData(const Workspace& ws, const TrainDataOptions& options, const text::TextEncoder& encoder) {
  Require(ws, layout::kGaussiansPly, "pretrained Gaussians", "carf_pretrain");
  Require(ws, layout::kQueriesJson, "queries", "carf_import_masks");
  Require(ws, layout::kMasksManifest, "pseudo masks", "carf_import_masks");
  if (options.need_pairs) Require(ws, layout::kPairsTsv, "view pairs", "carf_mine_pairs (or train with --views 1)");
  TrainingData data;
  data.gaussians = splat::ReadGaussiansPly(ws.Path(layout::kGaussiansPly));
  if (data.gaussians.size() == 0) ThrowInput("{}: no Gaussians", ws.Path(layout::kGaussiansPly).string());

  // Training views at the training resolution.
  fitting::ViewLoadOptions vo;
  vo.use_test_views = true;
  vo.test_views = options.test_views;
  vo.max_side = options.max_side;
  const fitting::ViewSet views = fitting::ViewSet::Load(ws.Path(layout::kUndistortedImages), ws.Path(layout::kUndistortedModel), vo);
  std::map<std::string, int> view_index;  // name -> TrainingSet view
  std::map<std::string, const fitting::TrainingView*> source_of;  // name -> its view at the source size
  std::vector<CameraDescriptor> descriptors;
  std::set<std::string> test_names(options.test_views.begin(), options.test_views.end());
  for (size_t i : views.TrainIndices()) {
    const fitting::TrainingView& v = views.views()[i];
    TrainView tv;
    tv.name = v.name;
    tv.width = v.camera.width;
    tv.height = v.camera.height;
    view_index[v.name] = static_cast<int>(data.set.views.size());
    source_of[v.name] = &v;
    data.set.views.push_back(tv);
    data.cameras.push_back(v.camera);
    descriptors.push_back(DescribeCamera(v.camera));
  }
  if (data.set.views.empty()) ThrowInput("no training view: every image is a test view");
  data.camera_stats = CameraStats::Of(descriptors);
  for (auto* arr : {&data.camera_stats.mean, &data.camera_stats.scale}) {
    for (double& x : *arr) x = static_cast<float>(x);  // what field.safetensors stores
  }
  for (size_t v = 0; v < data.set.views.size(); ++v) {
    data.set.views[v].camera = StandardisedCamera(data.camera_stats, data.cameras[v]);
  }

  // Queries and their word states.
  const fs::path queries_path = ws.Path(layout::kQueriesJson);
  const masks::QuerySet queries = masks::ParseQueriesJson(ReadJsonFile(queries_path), queries_path.string());
  if (queries.empty()) ThrowInput("{}: no queries", queries_path.string());
  std::map<std::string, int> object_index;
  std::map<std::string, int> query_index;
  const fs::path cache = ws.writable() ? ws.Path(text::kWorkspaceTextCacheDir) : fs::path();
  const std::set<std::string> held_out(options.held_out_queries.begin(), options.held_out_queries.end());
  for (const std::string& id : held_out) {
    if (!queries.Find(id)) ThrowInput("--hold-out-queries: '{}' is no query of {}", id, queries_path.string());
  }
  if (held_out.size() == queries.size()) ThrowInput("--hold-out-queries holds out every query: none is left to train");
  for (const masks::Query& q : queries.queries()) {
    if (held_out.count(q.id)) {
      data.held_out.push_back(q);
      continue;
    }
    TrainQuery tq;
    tq.id = q.id;
    tq.text = q.text;
    const std::string object = q.object ? *q.object : "query:" + q.id;  // no object: its own
    const auto [it, fresh] = object_index.emplace(object, static_cast<int>(data.set.objects.size()));
    if (fresh) data.set.objects.push_back(object);
    tq.object = it->second;
    query_index[q.id] = static_cast<int>(data.set.queries.size());
    data.set.queries.push_back(std::move(tq));
  }

  // Pseudo masks of the training views (the manifest lists every stored mask).
  const fs::path manifest_path = ws.Path(layout::kMasksManifest);
  const json manifest = ReadJsonFile(manifest_path);
  if (!manifest.contains("masks") || !manifest["masks"].is_array()) {
    ThrowInput("{}: no \"masks\" list", manifest_path.string());
  }
  for (const json& m : manifest["masks"]) {
    std::string query, image, file;
    try {
      query = m.at("query").get<std::string>();
      image = m.at("image").get<std::string>();
      file = m.at("file").get<std::string>();
    } catch (const json::exception&) {
      ThrowInput("{}: a mask entry lacks query, image or file", manifest_path.string());
    }
    if (held_out.count(query)) {
      ++data.num_held_out_masks;
      continue;
    }
    const auto qit = query_index.find(query);
    if (qit == query_index.end()) ThrowInput("{}: mask of unknown query '{}'", manifest_path.string(), query);
    if (test_names.count(image)) {
      ++data.num_test_masks_ignored;
      continue;
    }
    const auto vit = view_index.find(image);
    if (vit == view_index.end()) ThrowInput("{}: mask of unknown image '{}'", manifest_path.string(), image);
    const int v = vit->second;
    const fitting::TrainingView* source = source_of.at(image);
    TrainQuery& tq = data.set.queries[static_cast<size_t>(qit->second)];
    const TrainView& view = data.set.views[static_cast<size_t>(v)];
    tq.masks.push_back(LoadMask(ws.Path(layout::kMasksDir) / file, source->source_width, source->source_height, view.width,
                                view.height));
    tq.mask_views.push_back(v);
    ++data.num_masks;
  }
  if (data.num_test_masks_ignored > 0) {
    log::Info("{} pseudo masks on test views are not used in training", data.num_test_masks_ignored);
  }
  if (!data.held_out.empty()) {
    log::Info("queries held out: {} ({} of their pseudo masks unused)", data.held_out.size(), data.num_held_out_masks);
  }

  // GCLA pairs: both views training views, overlap at least the threshold.
  data.set.partners.assign(data.set.views.size(), {});
  std::vector<std::pair<int, int>> pairs;
  if (options.need_pairs) {
    std::ifstream in(ws.Path(layout::kPairsTsv));
    for (const pairs::PairRow& row : pairs::ReadPairsTsv(in, ws.Path(layout::kPairsTsv).string())) {
      const auto a = view_index.find(row.view_a), b = view_index.find(row.view_b);
      if (a == view_index.end() || b == view_index.end() || row.overlap < options.min_overlap) continue;
      pairs.emplace_back(a->second, b->second);
      data.set.partners[static_cast<size_t>(a->second)].push_back(b->second);
      data.set.partners[static_cast<size_t>(b->second)].push_back(a->second);
    }
    data.num_pairs = pairs.size();
  }
  for (TrainQuery& q : data.set.queries) {
    if (q.mask_views.empty()) {
      data.skipped_queries.push_back(q.id);
      continue;
    }
    std::set<int> masked(q.mask_views.begin(), q.mask_views.end());
    for (const auto& [a, b] : pairs) {
      if (masked.count(a) && masked.count(b)) q.pairs.emplace_back(a, b);
    }
    if (options.need_pairs && q.pairs.empty()) data.unpaired_queries.push_back(q.id);
  }
  if (data.skipped_queries.size() == data.set.queries.size()) {
    ThrowInput("{}: no query has a pseudo mask on a training view", manifest_path.string());
  }
  for (const std::string& id : data.skipped_queries) log::Warn("query {} has no pseudo mask on a training view: skipped", id);
  for (const std::string& id : data.unpaired_queries) {
    log::Warn("query {}: no pair of its masked views overlaps by >= {}; it trains on single views", id, options.min_overlap);
  }

  // Word states last: every check above runs before the text cache is written.
  for (TrainQuery& q : data.set.queries) q.words = WordStates(encoder, cache, q.text);
  for (const std::string& phrase : kCanonicalPhrases) data.set.canonical.push_back(WordStates(encoder, cache, phrase));

  data.positions = NormalisationOf(data.gaussians);
  data.set.positions = NormalisedPositions(data.gaussians, data.positions);
  return data;
}

TextStats TextStatsOf(const TrainingSet& set) {
  TextStats stats;
  Eigen::Index h = 0;
  for (const TrainQuery& q : set.queries) h = std::max(h, q.words.cols());
  if (h == 0) return stats;
  Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(h), sq = Eigen::ArrayXd::Zero(h);
  double rows = 0;
  for (const TrainQuery& q : set.queries) {
    if (q.mask_views.empty()) continue;  // skipped queries do not train
    for (Eigen::Index r = 0; r < q.words.rows(); ++r) {
      const Eigen::ArrayXd x = q.words.row(r).transpose().cast<double>().array();
      sum += x;
      sq += x * x;
      rows += 1;
    }
  }
  if (rows < 2) return stats;
  const Eigen::ArrayXd mean = sum / rows;
  const Eigen::ArrayXd var = (sq / rows - mean * mean).max(0.0);
  stats.mean.resize(static_cast<size_t>(h));
  stats.scale.resize(static_cast<size_t>(h));
  for (Eigen::Index k = 0; k < h; ++k) {
    stats.mean[static_cast<size_t>(k)] = static_cast<float>(mean[k]);
    // A dimension that never varies is centred only.
    stats.scale[static_cast<size_t>(k)] = var[k] > 1e-12 ? static_cast<float>(std::sqrt(var[k])) : 1.0f;
  }
  return stats;
}

void StandardiseWords(const TextStats& stats, Mat<float>* words) {
  if (stats.empty()) return;
  CARF_ASSERT(static_cast<size_t>(words->cols()) == stats.mean.size());
  for (Eigen::Index r = 0; r < words->rows(); ++r) {
    for (Eigen::Index k = 0; k < words->cols(); ++k) {
      (*words)(r, k) = ((*words)(r, k) - stats.mean[static_cast<size_t>(k)]) / stats.scale[static_cast<size_t>(k)];
    }
  }
}

void StandardiseWords(const TextStats& stats, TrainingSet* set) {
  for (TrainQuery& q : set->queries) StandardiseWords(stats, &q.words);
  for (Mat<float>& c : set->canonical) StandardiseWords(stats, &c);
}

}  // namespace carf::refer
