// The training checkpoint: a TrainerState in one little-endian binary file
// (gaussians/checkpoint/state.bin), written atomically.
//
// Layout (version 1): "CARFCKPT", u32 version, i64 step, i32 sh_degree,
// u64 N, then float arrays means, log_scales, rotations, logit_opacities, sh
// (each as u64 count + values); per Adam group (ParamGroup order) m, v and
// i64 step; statistics grad_accum (float), denom (i32), max_radii (float);
// the random engine's state as text (u64 length + bytes); view_order (u32
// array), u64 view_cursor; a JSON string of the run's options.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <string>

#include <nlohmann/json.hpp>

#include "carf/gs_train/trainer.h"

namespace carf::gs_train {

namespace fs = std::filesystem;

struct Checkpoint {
  TrainerState state;
  nlohmann::json options = nlohmann::json::object();
};

void WriteCheckpoint(const TrainerState& state, const nlohmann::json& options, std::ostream& out);
// Atomic (temporary file + rename); creates the parent folder.
void WriteCheckpoint(const TrainerState& state, const nlohmann::json& options, const fs::path& path);

// InputError naming `name` when the data is truncated, corrupt or inconsistent.
Checkpoint ReadCheckpoint(std::istream& in, const std::string& name);
Checkpoint ReadCheckpoint(const fs::path& path);

}  // namespace carf::gs_train
