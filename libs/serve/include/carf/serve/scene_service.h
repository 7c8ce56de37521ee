// What carf_serve answers, without HTTP (docs/serve.md): one workspace's
// field, Gaussians, views (with photos) and, when the workspace was
// evaluated against ground truth, the truth of its test views. Every call is
// safe from any thread: one mutex guards the predictor (see docs/serve.md
// for why not a pool). The answers of the last kCachedPhrases phrases are
// kept (their logits under every view: Q x views x N floats).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "carf/eval/ground_truth.h"
#include "carf/masks/workspace_images.h"
#include "carf/refer/field_predictor.h"
#include "carf/refer/query_views.h"
#include "carf/serve/orbit_rig.h"
#include "carf/splat/rasterizer.h"
#include "carf/splat/weight_cache.h"

namespace carf::serve {

inline constexpr size_t kCachedPhrases = 4;
inline constexpr size_t kMaxTextBytes = 512;
inline constexpr int kMaxImageSide = 1280;
inline constexpr int kStripDivisor = 4;  // the strip's areas are measured at 1/4 of each side

struct ViewInfo {
  size_t index = 0;
  std::string name;
  bool test = false;
  int width = 0, height = 0;
  bool truth = false;  // ground truth is known for this view (test views of an evaluated workspace)
};

struct ViewAnswer {
  size_t index = 0;
  std::string name;
  double area = 0;       // mask pixels / pixels, measured at 1 / kStripDivisor of each side
  double max_logit = 0;  // the rendered logit's maximum there
};

struct QueryAnswer {
  std::string text, trained_id;  // trained_id: "" for text the field was not trained on
  double ms = 0;                 // the time this call took
  bool cached = false;           // the phrase's logits were in the cache
  size_t selected = 0;           // Gaussians of the 3D selection
  std::vector<ViewAnswer> views;
};

enum class ViewKind { kPhoto, kOverlay, kHeat, kMask, kTruth };
// "photo", "overlay", "heat", "mask", "truth"; nullopt for anything else.
std::optional<ViewKind> ParseViewKind(const std::string& name);

class SceneService {
 public:
  // Loads everything once. InputError as carf_query's (no field, other
  // Gaussians, another text model).
  static std::unique_ptr<SceneService> Load(const std::filesystem::path& workspace,
                                            const std::filesystem::path& text_model_dir);

  const std::vector<ViewInfo>& views() const { return infos_; }
  // The view named by index ("3") or by image name or stem; nullopt if none.
  std::optional<size_t> FindView(const std::string& index_or_name) const;

  // InputError for empty text, text over kMaxTextBytes.
  QueryAnswer Query(const std::string& text);
  // A view as PNG: the photo, or the text's overlay / heat map / mask, or the
  // ground truth of the trained query with this text (InputError when there
  // is none). `divisor` >= 1 shrinks each side (thumbnails).
  std::string ViewPng(const std::string& text, size_t view, ViewKind kind, int divisor = 1);
  // The scene from the orbit camera (RGB from the Gaussians' SH), the text's
  // 3D selection tinted red (no tint for empty text). InputError for sizes
  // outside [16, kMaxImageSide] or a zoom <= 0.
  std::string OrbitPng(const std::string& text, const OrbitPose& pose, int width, int height);
  // The text's 3D selection as an Inria PLY (carf_query --export-ply's).
  std::string SelectionPly(const std::string& text);
  // The free camera's renders (the views' masks stay on the CPU).
  void set_device(splat::RasterDevice device) { device_ = device; }

 private:
  struct Phrase {
    std::string key;  // the folded text
    std::string text;
    std::vector<std::vector<float>> logits;  // per view
    // FieldPredictor::Selection, computed on first use: it renders every
    // training view, which a phrase's first mask does not wait for.
    std::optional<std::vector<uint32_t>> selection;
  };
  SceneService() = default;
  // The phrase's entry, computed and cached when new (the caller holds mu_).
  Phrase& PhraseFor(const std::string& text, bool* cached);
  const std::vector<uint32_t>& SelectionOf(Phrase& phrase);
  static void CheckText(const std::string& text);
  void CaptureStrip();
  // The view's render of `logits` at the strip's size, through its captured weights.
  refer::LogitImage StripImage(size_t view, const std::vector<float>& logits) const;

  std::mutex mu_;
  std::unique_ptr<refer::FieldPredictor> predictor_;
  std::vector<refer::QueryView> views_;
  std::vector<ViewInfo> infos_;
  std::unique_ptr<OrbitRig> rig_;
  std::list<Phrase> cache_;  // most recent first
  std::optional<eval::GroundTruth> truth_;
  std::optional<masks::WorkspaceImages> images_;
  // Per view, the compositing weights of its render at the strip's size
  // (captured once: the strip's renders are then sparse products, no
  // projection or sorting) and that render's alpha (the coverage of its masks).
  std::vector<splat::CompositingWeights> strip_weights_;
  std::vector<std::vector<float>> strip_alpha_;
  splat::RasterDevice device_ = splat::RasterDevice::kCpu;
};

}  // namespace carf::serve
