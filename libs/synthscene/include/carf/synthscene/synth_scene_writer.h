// Writes one complete synthetic scene folder: what a user would have
// (images/, queries.txt, masks/ for training views, optional
// masks_candidates/) and, apart from it, ground_truth/ (true cameras as a
// COLMAP text model, instance masks for every view, the test-view list,
// object attributes and positions, query targets). Layout: docs/synth.md.
//
// The folder is built under a temporary sibling and renamed into place, so
// an interrupted run leaves the previous scene (or nothing).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "carf/synthscene/camera_rig.h"
#include "carf/synthscene/expressions.h"
#include "carf/synthscene/pseudo_masks.h"
#include "carf/synthscene/ray_tracer.h"
#include "carf/synthscene/scene_generator.h"

namespace carf::synth {

namespace fs = std::filesystem;

struct SynthOptions {
  uint64_t seed = 0;
  fs::path out_dir;
  bool overwrite = false;  // replace an existing carf_synth folder (never anything else)
  SceneOptions scene;
  CameraRigOptions cameras;
  RenderOptions render;
  PseudoMaskOptions masks;
  ExpressionOptions expressions;
  int test_every = 8;      // views with index % test_every == 0 are test views (no pseudo masks); 0 = none
  int candidates = 0;      // K candidate masks per (query, training view); 0 = none
  int jpeg_quality = 92;   // for --format jpg
  std::string command;     // the command line, recorded in the folder's README.md

  void Check() const;  // throws InputError
};

struct SynthSummary {
  int num_views = 0;
  int num_test_views = 0;
  int num_objects = 0;
  int num_queries = 0;
  int scene_attempt = 0;   // how many scenes were drawn before one was describable
  int masks_target = 0;    // pseudo masks on the right object
  int masks_distractor = 0;
  int masks_empty = 0;     // target visible, no mask written
  int masks_not_visible = 0;
  double render_seconds = 0.0;
  double total_seconds = 0.0;
};

SynthSummary WriteSynthScene(const SynthOptions& options);

}  // namespace carf::synth
