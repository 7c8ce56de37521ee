#include "carf/serve/scene_service.h"

#include <algorithm>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carf/core/error.h"
#include "carf/core/image_write.h"
#include "carf/core/log.h"
#include "carf/core/workspace.h"
#include "carf/masks/mask_image.h"
#include "carf/masks/queries.h"
#include "carf/refer/query_images.h"
#include "carf/splat/ply_io.h"
#include "carf/splat/rasterizer.h"

namespace carf::serve {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

constexpr std::array<float, 3> kTint{1.0f, 0.1f, 0.1f};

// The camera with each side divided by `divisor` (intrinsics scaled alike).
splat::RasterCamera Shrunk(const splat::RasterCamera& c, int divisor) {
  if (divisor <= 1) return c;
  splat::RasterCamera s = c;
  s.width = std::max(1, c.width / divisor);
  s.height = std::max(1, c.height / divisor);
  const double kx = static_cast<double>(s.width) / c.width, ky = static_cast<double>(s.height) / c.height;
  s.fx *= kx;
  s.cx *= kx;
  s.fy *= ky;
  s.cy *= ky;
  return s;
}

std::vector<float> ShrunkPhoto(const std::vector<float>& rgb, int width, int height, int w, int h) {
  if (rgb.empty() || (w == width && h == height)) return rgb;
  const size_t plane = static_cast<size_t>(width) * height, small = static_cast<size_t>(w) * h;
  std::vector<float> out(3 * small);
  for (int c = 0; c < 3; ++c) {
    const cv::Mat in(height, width, CV_32FC1, const_cast<float*>(rgb.data() + c * plane));
    cv::Mat o(h, w, CV_32FC1, out.data() + c * small);
    cv::resize(in, o, o.size(), 0, 0, cv::INTER_AREA);
  }
  return out;
}

}  // namespace

std::optional<ViewKind> ParseViewKind(const std::string& name) {
  if (name == "photo") return ViewKind::kPhoto;
  if (name == "overlay") return ViewKind::kOverlay;
  if (name == "heat") return ViewKind::kHeat;
  if (name == "mask") return ViewKind::kMask;
  if (name == "truth") return ViewKind::kTruth;
  return std::nullopt;
}

std::unique_ptr<SceneService> SceneService::Load(const fs::path& workspace, const fs::path& text_model_dir) {
  std::unique_ptr<SceneService> s(new SceneService());
  Workspace ws = Workspace::Open(workspace, Workspace::Mode::kReadOnly);
  s->predictor_ = refer::FieldPredictor::Load(ws, text_model_dir);
  s->views_ = refer::LoadWorkspaceViews(ws, {}, refer::ViewChoice::kAll);
  const nlohmann::json& info = s->predictor_->field().info;
  std::vector<std::string> test;
  for (const auto& v : info.value("split", nlohmann::json::object()).value("test_views", nlohmann::json::array())) {
    test.push_back(v.get<std::string>());
  }
  // The ground truth the workspace was last evaluated against (carf_eval's record), when it is still there.
  const StageRecord eval = ws.Stage("eval");
  const std::string truth_dir = eval.flags.value("ground_truth", "");
  if (eval.status == StageStatus::kDone && !truth_dir.empty() && fs::is_directory(truth_dir)) {
    try {
      std::vector<masks::Query> qs;
      for (const auto& q : info.value("queries", nlohmann::json::array())) {
        masks::Query query{q.value("id", ""), q.value("text", ""), std::nullopt};
        if (q.contains("object") && q["object"].is_string()) query.object = q["object"].get<std::string>();
        qs.push_back(query);
      }
      s->truth_.emplace(eval::GroundTruth::Open(truth_dir, masks::QuerySet(qs)));
      s->images_.emplace(masks::WorkspaceImages::Load(ws.root()));
    } catch (const InputError& e) {
      log::Warn("ground truth {}: {}; serving without it", truth_dir, e.what());
      s->truth_.reset();
    }
  }
  std::vector<splat::RasterCamera> train_cameras, all;
  for (size_t i = 0; i < s->views_.size(); ++i) {
    const refer::QueryView& v = s->views_[i];
    ViewInfo vi;
    vi.index = i;
    vi.name = v.name;
    vi.test = std::find(test.begin(), test.end(), v.name) != test.end();
    vi.width = v.camera.width;
    vi.height = v.camera.height;
    vi.truth = vi.test && s->truth_.has_value();
    s->infos_.push_back(vi);
    all.push_back(v.camera);
    if (!vi.test) train_cameras.push_back(v.camera);
  }
  s->rig_ = std::make_unique<OrbitRig>(train_cameras.empty() ? all : train_cameras);
  s->CaptureStrip();
  s->predictor_->PrepareUnseenText();  // measured once here, not on a user's first unseen phrase
  log::Info("serving {}: {} Gaussians, {} views ({} test), ground truth {}", ws.root().string(),
            s->predictor_->gaussians().size(), s->views_.size(), s->views_.size() - train_cameras.size(),
            s->truth_ ? truth_dir : std::string("none"));
  return s;
}

void SceneService::CaptureStrip() {
  const splat::GaussianSet& g = predictor_->gaussians();
  const std::vector<float> ones(g.size(), 1.0f);
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterOptions raster;
  raster.render_depth = false;
  size_t bytes = 0;
  for (const refer::QueryView& v : views_) {
    splat::RasterizeForward(splat::FeatureInputs(g, ones.data(), 1), Shrunk(v.camera, kStripDivisor), raster, &ctx, &out);
    strip_weights_.emplace_back();
    splat::CaptureCompositingWeights(ctx, &strip_weights_.back());
    bytes += strip_weights_.back().bytes();
    strip_alpha_.push_back(out.alpha);
  }
  log::Info("the strip's weights: {} views at 1/{} size, {:.1f} MB", views_.size(), kStripDivisor, bytes / 1048576.0);
}

refer::LogitImage SceneService::StripImage(size_t view, const std::vector<float>& logits) const {
  refer::LogitImage image;
  image.width = strip_weights_[view].width;
  image.height = strip_weights_[view].height;
  splat::RenderWithWeights(strip_weights_[view], logits.data(), 1, &image.logit);
  image.alpha = strip_alpha_[view];
  return image;
}

std::optional<size_t> SceneService::FindView(const std::string& key) const {
  if (!key.empty() && std::all_of(key.begin(), key.end(), [](char c) { return c >= '0' && c <= '9'; }) && key.size() < 10) {
    const size_t i = std::stoul(key);
    if (i < infos_.size()) return i;
    return std::nullopt;
  }
  for (const ViewInfo& v : infos_) {
    if (v.name == key || fs::path(v.name).replace_extension().string() == key) return v.index;
  }
  return std::nullopt;
}

void SceneService::CheckText(const std::string& text) {
  if (text.size() > kMaxTextBytes) ThrowInput("text is {} bytes; at most {}", text.size(), kMaxTextBytes);
  if (masks::FoldQueryText(text).empty()) ThrowInput("text is empty");
}

SceneService::Phrase& SceneService::PhraseFor(const std::string& text, bool* cached) {
  const std::string key = masks::FoldQueryText(text);
  for (auto it = cache_.begin(); it != cache_.end(); ++it) {
    if (it->key != key) continue;
    cache_.splice(cache_.begin(), cache_, it);
    *cached = true;
    return cache_.front();
  }
  *cached = false;
  Phrase p;
  p.key = key;
  p.text = text;
  std::vector<splat::RasterCamera> cameras;
  for (const refer::QueryView& v : views_) cameras.push_back(v.camera);
  p.logits = predictor_->Logits(text, cameras);
  cache_.push_front(std::move(p));
  if (cache_.size() > kCachedPhrases) cache_.pop_back();
  return cache_.front();
}

const std::vector<uint32_t>& SceneService::SelectionOf(Phrase& phrase) {
  if (!phrase.selection) phrase.selection = predictor_->Selection(phrase.text);
  return *phrase.selection;
}

QueryAnswer SceneService::Query(const std::string& text) {
  CheckText(text);
  const auto start = Clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  QueryAnswer a;
  a.text = text;
  a.trained_id = predictor_->TrainedId(text);
  Phrase& p = PhraseFor(text, &a.cached);
  a.selected = SelectionOf(p).size();
  for (size_t v = 0; v < views_.size(); ++v) {
    const refer::LogitImage image = StripImage(v, p.logits[v]);
    ViewAnswer va;
    va.index = v;
    va.name = views_[v].name;
    va.area = masks::MaskAreaFraction(image.Mask());
    va.max_logit = image.logit.empty() ? 0.0 : *std::max_element(image.logit.begin(), image.logit.end());
    a.views.push_back(va);
  }
  a.ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return a;
}

std::string SceneService::ViewPng(const std::string& text, size_t view, ViewKind kind, int divisor) {
  CARF_ASSERT(view < views_.size());
  divisor = std::clamp(divisor, 1, 16);
  const refer::QueryView& v = views_[view];
  const splat::RasterCamera cam = Shrunk(v.camera, divisor);
  const std::vector<float> rgb = ShrunkPhoto(v.rgb, v.camera.width, v.camera.height, cam.width, cam.height);
  if (kind == ViewKind::kPhoto) return EncodePng(refer::PhotoMat(rgb, cam.width, cam.height));
  CheckText(text);
  std::lock_guard<std::mutex> lock(mu_);
  if (kind == ViewKind::kTruth) {
    const std::optional<size_t> q = predictor_->TrainedIndex(text);
    if (!truth_ || !infos_[view].truth || !q) ThrowInput("no ground truth for \"{}\" on {}", text, v.name);
    const std::string id = predictor_->field().info["queries"][*q].value("id", "");
    const std::optional<masks::MaskImage> m = eval::WarpedTruth(*truth_, *images_, id, v.name);
    if (!m) ThrowInput("no ground truth for \"{}\" on {}", text, v.name);
    cv::Mat overlay = refer::Overlay(v.rgb, *m, {0.0f, 1.0f, 0.0f});
    if (divisor > 1) cv::resize(overlay, overlay, cv::Size(cam.width, cam.height), 0, 0, cv::INTER_AREA);
    return EncodePng(overlay);
  }
  bool cached = false;
  const Phrase& p = PhraseFor(text, &cached);
  // A strip thumbnail goes through the captured weights (a sparse product, no rasterisation).
  const refer::LogitImage image = divisor == kStripDivisor ? StripImage(view, p.logits[view]) : predictor_->Render(p.logits[view], cam);
  const masks::MaskImage mask = image.Mask();
  switch (kind) {
    case ViewKind::kOverlay: return EncodePng(refer::Overlay(rgb, mask, kTint));
    case ViewKind::kHeat: return EncodePng(refer::HeatMap(image));
    case ViewKind::kMask: return EncodePng(refer::MaskToMat(mask));
    default: break;
  }
  ThrowInput("unknown view kind");
}

std::string SceneService::OrbitPng(const std::string& text, const OrbitPose& pose, int width, int height) {
  if (width < 16 || height < 16 || width > kMaxImageSide || height > kMaxImageSide) {
    ThrowInput("image size {}x{} outside [16, {}]", width, height, kMaxImageSide);
  }
  if (!(pose.zoom > 0) || !std::isfinite(pose.zoom) || !std::isfinite(pose.azimuth_deg) || !std::isfinite(pose.elevation_deg)) {
    ThrowInput("the orbit needs finite angles and a zoom > 0");
  }
  if (!text.empty()) CheckText(text);
  const splat::RasterCamera cam = rig_->Camera(pose, width, height);
  std::lock_guard<std::mutex> lock(mu_);
  const splat::GaussianSet& g = predictor_->gaussians();
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterOptions raster;
  raster.render_depth = false;
  raster.device = device_;
  splat::RasterizeForward(splat::ShInputs(g), cam, raster, &ctx, &out);
  std::vector<float> rgb = std::move(out.image);
  if (!text.empty()) {
    bool cached = false;
    Phrase& p = PhraseFor(text, &cached);
    std::vector<float> indicator(g.size(), 0.0f);
    for (uint32_t i : SelectionOf(p)) indicator[i] = 1.0f;
    splat::RasterizeForward(splat::FeatureInputs(g, indicator.data(), 1), cam, raster, &ctx, &out);
    // Each pixel moves towards red by the share of its weight the selection carries.
    const size_t plane = static_cast<size_t>(width) * height;
    for (size_t px = 0; px < plane; ++px) {
      const float s = 0.6f * std::clamp(out.image[px], 0.0f, 1.0f);
      for (int c = 0; c < 3; ++c) rgb[c * plane + px] = (1 - s) * rgb[c * plane + px] + s * kTint[static_cast<size_t>(c)];
    }
  }
  return EncodePng(refer::PhotoMat(rgb, width, height));
}

std::string SceneService::SelectionPly(const std::string& text) {
  CheckText(text);
  std::lock_guard<std::mutex> lock(mu_);
  bool cached = false;
  Phrase& p = PhraseFor(text, &cached);
  std::ostringstream out;
  splat::WriteGaussiansPly(refer::GaussianSubset(predictor_->gaussians(), SelectionOf(p)), out);
  return out.str();
}

}  // namespace carf::serve
