// Workspaces of synthetic scenes for the stage tests.
#pragma once

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/workspace.h"
#include "carf/gs_train/pretrain_stage.h"
#include "synthetic_scene.h"
#include "view_png.h"

namespace carf::gs_train::testing {

namespace fs = std::filesystem;

// ws/ with colmap/undistorted/{images,sparse} of a synthetic scene.
inline fs::path MakeWorkspace(const fs::path& root, const SyntheticScene& s, bool write_model = true) {
  Workspace::Open(root, Workspace::Mode::kCreate);
  const fs::path images = root / "colmap/undistorted/images";
  fs::create_directories(images);
  for (const auto& [id, image] : s.model.images) WritePng(images / image.name, s.images[id - 1]);
  if (write_model) {
    fs::create_directories(root / "colmap/undistorted/sparse");
    colmap::WriteReconstruction(s.model, root / "colmap/undistorted/sparse", colmap::ModelFormat::kText);
  }
  return root;
}

inline PretrainStageOptions SmallRun(const fs::path& ws, int64_t steps) {
  PretrainStageOptions o;
  o.workspace = ws;
  PretrainOptions& p = o.pretrain;
  p.views.test_every = 4;
  p.train.steps = steps;
  p.train.lr.position_decay_steps = steps;
  p.train.sh_degree_interval = 10;
  p.train.densify_from = 5;
  p.train.densify_until = steps;
  p.train.densify_interval = 10;
  p.train.opacity_reset_interval = 25;
  p.train.densify.grad_threshold = 1e-5;
  p.train.densify.max_gaussians = 1500;
  p.checkpoint_every = 10;
  p.log_every = 5;
  p.eval_steps = {20};
  return o;
}

}  // namespace carf::gs_train::testing
