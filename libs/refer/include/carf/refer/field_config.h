// The referring field's dimensions and switches (design notes §6): what a
// field is, as opposed to how it is trained (train_options.h). Stored in
// field/config.json so that inference rebuilds the same model.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace carf::refer {

// How the camera embedding enters (--cam-fusion; --no-cam is kNone).
enum class CamFusion { kNone, kMlp, kPost, kLang };
// How the contrastive loss ranks Gaussians for its top-tau pooling (--selection).
enum class Selection { kCosine, kLerf };

const char* CamFusionName(CamFusion f);
const char* SelectionName(Selection s);
// InputError naming the flag for an unknown name.
CamFusion ParseCamFusion(const std::string& name);
Selection ParseSelection(const std::string& name);

inline constexpr int kCameraDescriptorSize = 16;  // vec(R) 9, t 3, fx/W, fy/H, cx/W, cy/H

struct FieldConfig {
  int feature_dim = 16;                 // per-Gaussian referring feature f_i
  int dim = 128;                        // d: G, P, E, g
  int text_hidden = 384;                // H of the text encoder (384 MiniLM, 768 / 1024 BERT base / large)
  std::vector<int> feature_mlp = {32, 64};   // hidden widths of 16 -> 32 -> 64 -> d
  std::vector<int> position_mlp = {16, 64};  // 3 -> 16 -> 64 -> d
  std::vector<int> text_mlp = {512, 256};    // H -> 512 -> 256 -> d
  std::vector<int> camera_mlp = {64, 128};   // 16 -> 64 -> 128 -> d
  CamFusion cam_fusion = CamFusion::kMlp;
  Selection selection = Selection::kCosine;
  double layer_norm_eps = 1e-5;
  double contrastive_temperature = 0.1;
  // ebar, the text direction of the logit m_i = (g_i + f_cam) . ebar: the sum
  // of the word embeddings (the paper; the logit's scale then grows with the
  // query's length) or their mean (--text-mean).
  bool text_mean = false;
  // The softmax over Gaussians A = softmax_N(E G^T s): s = 1 (the paper; it
  // turns near-argmax as the features grow) or 1/sqrt(d) (--scaled-softmax),
  // as the softmax over words.
  bool scaled_softmax = false;
  // A learned scale of the logits, m = exp(logit_scale) (g + f_cam) . ebar
  // (--logit-scale; init 1): g is LayerNorm'd and ebar comes from the slow text
  // MLP, so without it the logits' range grows only as fast as ebar does.
  bool logit_scale = false;
  // The word states enter standardised per dimension by the training
  // queries' words (--text-standardise; field.safetensors' text_stats): the
  // encoder's states of short phrases share much of their direction, and the
  // slow text MLP barely turns them in a short run, so without it which of
  // two look-alike queries wins a Gaussian was left to the seed
  // (docs/refer.md, "The quick preset").
  bool text_standardise = false;
  double gaussian_softmax_scale() const { return scaled_softmax ? 1.0 / std::sqrt(static_cast<double>(dim)) : 1.0; }

  bool uses_camera() const { return cam_fusion != CamFusion::kNone; }
  // InputError for non-positive sizes.
  void Check() const;
  nlohmann::json ToJson() const;
  // InputError naming `source` for missing or bad fields.
  static FieldConfig FromJson(const nlohmann::json& j, const std::string& source);
};

}  // namespace carf::refer
