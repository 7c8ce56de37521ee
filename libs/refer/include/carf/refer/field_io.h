// field/ on disk (docs/refer.md):
//   field/field.safetensors  every trained tensor by its layout name (F32,
//                            weights in x out), plus camera_stats.mean /
//                            camera_stats.scale (16) and positions.center (3) /
//                            positions.scale (1): what inference standardises with
//   field/config.json        {"format": "carf-field", "version": 1, "model": FieldConfig,
//                            "num_gaussians", "text_model": {...}, "queries": [...],
//                            "training": {...}, ...}
//   field/checkpoint/state.bin  the TrainerState for --resume (below)
// A lift (carf_train --method lift, lift.h) has "method": "lift" in
// config.json, no "model", and in field.safetensors lift.vote and
// lift.support (Q x N, the queries in config.json's order) beside the
// statistics, and lift.logit (Q x N) when the lift was fitted (--lift-fit).
// A field with "text_standardise" holds text_stats.mean / text_stats.scale (H).
// The safetensors file is standard, so the weights load in any framework.
//
// Checkpoint layout (little-endian): "CARFFCK1", u32 version (2), i64 step,
// u64 P, f32 params[P]; u64 A (0 or P), f32 average[A]; per lr group: u64 n, f32 m[n], f32 v[n], i64 step;
// u64 length + the random engine's state as text; u64 length + a JSON string
// that must match on resume (options, inputs).
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carf/refer/camera_descriptor.h"
#include "carf/refer/field_params.h"
#include "carf/refer/trainer.h"

namespace carf::refer {

namespace fs = std::filesystem;

inline constexpr const char* kFieldWeightsFile = "field.safetensors";
inline constexpr const char* kFieldConfigFile = "config.json";

struct PositionNormalisation {
  std::array<float, 3> center{0, 0, 0};
  float scale = 1;
};

// The word states' standardisation (FieldConfig::text_standardise).
struct TextStats {
  std::vector<float> mean, scale;  // H each; empty: the states enter as they are
  bool empty() const { return mean.empty(); }
};

struct FieldFiles {
  bool lift = false;            // "method": "lift": votes instead of a model
  FieldConfig config;           // the trained field's (unused for a lift)
  size_t num_gaussians = 0;
  AlignedVector<float> params;  // layout order (empty for a lift)
  std::vector<float> lift_vote, lift_support;  // a lift: Q x N, per query of info["queries"]
  std::vector<float> lift_logit;               // a fitted lift: Q x N (else empty)
  // A field's guarded queries (lift_guard.h; config "guard"."lifted", indices
  // into info["queries"]) and the lift's logits that answer them: G x N.
  std::vector<size_t> guarded;
  std::vector<float> guard_logit;
  CameraStats camera_stats;
  PositionNormalisation positions;
  TextStats text_stats;  // text_stats.mean / text_stats.scale (H) when the field standardises its words
  nlohmann::json info = nlohmann::json::object();  // text model, queries, training, inputs
};

// Writes both files into `dir` (created), each atomically.
void WriteField(const fs::path& dir, const FieldFiles& field);
// InputError naming the file when missing, corrupt, or inconsistent with its config.
FieldFiles ReadField(const fs::path& dir);

// Minimal safetensors writer (F32 tensors, row-major), atomic.
struct NamedTensor {
  std::string name;
  std::vector<int64_t> shape;
  const float* data = nullptr;
};
void WriteSafetensors(const fs::path& path, const std::vector<NamedTensor>& tensors);

// `record`: a JSON object stored with the state (the flags and inputs a
// resume must match, and whatever else the writer notes).
void WriteTrainerCheckpoint(const fs::path& path, const TrainerState& state, const nlohmann::json& record);
// InputError when the file is damaged, a key of `match` is missing from the
// stored record or differs (the message says which), or the parameter count
// differs from `num_params`. Keys the record has beyond `match` are not
// compared; *stored (when non-null) receives the whole record.
TrainerState ReadTrainerCheckpoint(const fs::path& path, const nlohmann::json& match, size_t num_params,
                                   nlohmann::json* stored = nullptr);

}  // namespace carf::refer
