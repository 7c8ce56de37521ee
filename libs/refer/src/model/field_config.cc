#include "carf/refer/field_config.h"

#include "carf/core/error.h"

namespace carf::refer {

const char* CamFusionName(CamFusion f) {
  switch (f) {
    case CamFusion::kNone: return "none";
    case CamFusion::kMlp: return "mlp";
    case CamFusion::kPost: return "post";
    case CamFusion::kLang: return "lang";
  }
  return "?";
}

const char* SelectionName(Selection s) { return s == Selection::kCosine ? "cosine" : "lerf"; }

CamFusion ParseCamFusion(const std::string& name) {
  for (CamFusion f : {CamFusion::kNone, CamFusion::kMlp, CamFusion::kPost, CamFusion::kLang}) {
    if (name == CamFusionName(f)) return f;
  }
  ThrowInput("--cam-fusion: unknown value '{}' (expected mlp, post or lang)", name);
}

Selection ParseSelection(const std::string& name) {
  if (name == "cosine") return Selection::kCosine;
  if (name == "lerf") return Selection::kLerf;
  ThrowInput("--selection: unknown value '{}' (expected cosine or lerf)", name);
}

void FieldConfig::Check() const {
  auto positive = [](int v, const char* what) {
    if (v <= 0) ThrowInput("field config: {} must be positive (got {})", what, v);
  };
  positive(feature_dim, "feature_dim");
  positive(dim, "dim");
  positive(text_hidden, "text_hidden");
  for (const auto* widths : {&feature_mlp, &position_mlp, &text_mlp, &camera_mlp}) {
    for (int w : *widths) positive(w, "an MLP width");
  }
  if (!(layer_norm_eps > 0)) ThrowInput("field config: layer_norm_eps must be positive");
  if (!(contrastive_temperature > 0)) ThrowInput("field config: contrastive_temperature must be positive");
}

nlohmann::json FieldConfig::ToJson() const {
  return {{"feature_dim", feature_dim},
          {"dim", dim},
          {"text_hidden", text_hidden},
          {"feature_mlp", feature_mlp},
          {"position_mlp", position_mlp},
          {"text_mlp", text_mlp},
          {"camera_mlp", camera_mlp},
          {"cam_fusion", CamFusionName(cam_fusion)},
          {"selection", SelectionName(selection)},
          {"layer_norm_eps", layer_norm_eps},
          {"contrastive_temperature", contrastive_temperature},
          {"text_mean", text_mean},
          {"scaled_softmax", scaled_softmax},
          {"logit_scale", logit_scale},
          {"text_standardise", text_standardise}};
}

FieldConfig FieldConfig::FromJson(const nlohmann::json& j, const std::string& source) {
  FieldConfig c;
  try {
    c.feature_dim = j.at("feature_dim").get<int>();
    c.dim = j.at("dim").get<int>();
    c.text_hidden = j.at("text_hidden").get<int>();
    c.feature_mlp = j.at("feature_mlp").get<std::vector<int>>();
    c.position_mlp = j.at("position_mlp").get<std::vector<int>>();
    c.text_mlp = j.at("text_mlp").get<std::vector<int>>();
    c.camera_mlp = j.at("camera_mlp").get<std::vector<int>>();
    c.cam_fusion = ParseCamFusion(j.at("cam_fusion").get<std::string>());
    c.selection = ParseSelection(j.at("selection").get<std::string>());
    c.layer_norm_eps = j.at("layer_norm_eps").get<double>();
    c.contrastive_temperature = j.at("contrastive_temperature").get<double>();
    c.text_mean = j.value("text_mean", false);  // absent in fields written before the switches
    c.scaled_softmax = j.value("scaled_softmax", false);
    c.logit_scale = j.value("logit_scale", false);
    c.text_standardise = j.value("text_standardise", false);
    c.Check();
  } catch (const nlohmann::json::exception& e) {
    ThrowInput("{}: bad field config: {}", source, e.what());
  } catch (const InputError& e) {
    ThrowInput("{}: {}", source, e.what());
  }
  return c;
}

}  // namespace carf::refer
