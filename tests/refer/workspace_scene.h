// A small workspace for the referring-field stage tests, written straight
// from known geometry (no SfM, no pretraining): three objects made of
// Gaussian blobs on a ground layer, 16 views around them, the exact object
// masks as pseudo masks (a few views left out, as a segmenter that missed),
// queries with an object column, neighbouring-view pairs, and a tiny random
// BERT as the text model.
#pragma once

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/fitting/random.h"
#include "carf/masks/mask_io.h"
#include "carf/masks/queries.h"
#include "carf/splat/ply_io.h"
#include "gs_train/synthetic_scene.h"
#include "gs_train/view_png.h"
#include "text/text_test_util.h"

namespace carf::refer::testing {

namespace fs = std::filesystem;

struct SceneWorkspace {
  fs::path ws, text_model;
  splat::GaussianSet gaussians;
  std::vector<int> object_of;                    // per Gaussian: 0..2, or -1 (ground)
  std::vector<std::string> view_names;
  std::vector<splat::RasterCamera> cameras;
  std::map<std::string, std::vector<masks::MaskImage>> truth;  // object -> per view
};

inline const std::vector<std::string> kObjects = {"chair", "table", "lamp"};

// The mask of object `k`: pixels where its Gaussians carry at least half the rendered weight.
inline masks::MaskImage ObjectMask(const splat::GaussianSet& g, const std::vector<int>& object_of, int k,
                                   const splat::RasterCamera& cam) {
  std::vector<float> indicator(g.size());
  for (size_t i = 0; i < g.size(); ++i) indicator[i] = object_of[i] == k ? 1.0f : 0.0f;
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterizeForward(splat::FeatureInputs(g, indicator.data(), 1), cam, splat::RasterOptions{}, &ctx, &out);
  masks::MaskImage m(cam.width, cam.height);
  for (size_t p = 0; p < m.pixels.size(); ++p) m.pixels[p] = out.image[p] >= 0.5f ? 255 : 0;
  return m;
}

inline SceneWorkspace MakeSceneWorkspace(const fs::path& root, int num_views = 16, int width = 64, int height = 48) {
  SceneWorkspace s;
  s.ws = root / "ws";
  s.text_model = root / "tiny_bert";
  text::testing::WriteTinyBert(s.text_model);
  fitting::Rng rng(11);
  auto u = [&] { return fitting::Uniform01(rng); };
  splat::GaussianSet& g = s.gaussians;
  g.sh_degree = 0;
  const Eigen::Vector3d centres[3] = {{-0.7, 0.0, 0.0}, {0.7, 0.0, 0.0}, {0.0, 0.0, 0.75}};
  const Eigen::Vector3d colours[3] = {{0.9, 0.1, 0.1}, {0.6, 0.4, 0.2}, {0.9, 0.9, 0.2}};
  std::vector<std::array<float, 10>> rows;  // x y z, log-scale xyz, rgb, object
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < 120; ++i) {
      Eigen::Vector3d d;
      do {
        d = Eigen::Vector3d(2 * u() - 1, 2 * u() - 1, 2 * u() - 1);
      } while (d.norm() > 1);
      const Eigen::Vector3d p = centres[k] + 0.25 * d;
      const float ls = static_cast<float>(std::log(0.05 + 0.03 * u()));
      rows.push_back({float(p.x()), float(p.y()), float(p.z()), ls, ls, ls, float(colours[k].x()),
                      float(colours[k].y()), float(colours[k].z()), float(k)});
    }
  }
  for (int i = 0; i < 500; ++i) {  // the ground: flat grey discs below the objects
    rows.push_back({float(3 * u() - 1.5), 0.3f, float(3 * u() - 1.5), std::log(0.12f), std::log(0.01f),
                    std::log(0.12f), 0.5f, 0.5f, 0.5f, -1.0f});
  }
  g.Resize(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      g.means[i * 3 + a] = rows[i][a];
      g.log_scales[i * 3 + a] = rows[i][3 + a];
      g.sh[i * 3 + a] = (rows[i][6 + a] - 0.5f) / 0.28209479177387814f;
    }
    g.logit_opacities[i] = 3.0f;
    s.object_of.push_back(static_cast<int>(rows[i][9]));
  }

  // Views on a circle above the objects; a PINHOLE model without points.
  colmap::Reconstruction model;
  model.cameras.emplace(1, colmap::Camera::Pinhole(1, width, height, 50, 50, width / 2.0, height / 2.0));
  Workspace::Open(s.ws, Workspace::Mode::kCreate);
  fs::create_directories(s.ws / "colmap/undistorted/images");
  for (int v = 0; v < num_views; ++v) {
    const double theta = 2 * M_PI * v / num_views;
    const Eigen::Vector3d c(3.2 * std::cos(theta), -1.4, 3.2 * std::sin(theta));
    const splat::RasterCamera cam = gs_train::testing::LookAtCamera(c, width, height, 50);
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02d.png", v);
    s.view_names.push_back(name);
    s.cameras.push_back(cam);
    gs_train::testing::WritePng(s.ws / "colmap/undistorted/images" / name, gs_train::testing::Render(g, cam));
    colmap::Image image;
    image.image_id = static_cast<colmap::image_t>(v + 1);
    image.camera_id = 1;
    image.name = name;
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = cam.cam_from_world_rotation[i * 3 + j];
    }
    image.cam_from_world_rotation = Eigen::Quaterniond(r).normalized();
    image.cam_from_world_translation = Eigen::Vector3d(cam.cam_from_world_translation[0],
                                                       cam.cam_from_world_translation[1],
                                                       cam.cam_from_world_translation[2]);
    model.images.emplace(image.image_id, image);
  }
  fs::create_directories(s.ws / "colmap/undistorted/sparse");
  colmap::WriteReconstruction(model, s.ws / "colmap/undistorted/sparse", colmap::ModelFormat::kText);
  fs::create_directories(s.ws / "gaussians");
  splat::WriteGaussiansPly(g, s.ws / "gaussians/point_cloud.ply");

  // Queries, masks (every view but a few missed ones), pairs.
  const masks::QuerySet queries({{"q000", "the red chair", std::string("chair")},
                                 {"q001", "the chair left of the table", std::string("chair")},
                                 {"q002", "the wooden table", std::string("table")},
                                 {"q003", "the table near the window", std::string("table")},
                                 {"q004", "the small lamp", std::string("lamp")}});
  WriteFileAtomic(s.ws / "queries.json", queries.ToJson().dump(2));
  for (int k = 0; k < 3; ++k) {
    for (int v = 0; v < num_views; ++v) s.truth[kObjects[k]].push_back(ObjectMask(g, s.object_of, k, s.cameras[v]));
  }
  nlohmann::json entries = nlohmann::json::array();
  for (const masks::Query& q : queries.queries()) {
    const int k = static_cast<int>(std::find(kObjects.begin(), kObjects.end(), *q.object) - kObjects.begin());
    for (int v = 0; v < num_views; ++v) {
      if ((v + k) % 5 == 3) continue;  // the segmenter missed these
      const std::string file = q.id + "/" + fs::path(s.view_names[v]).replace_extension(".png").string();
      fs::create_directories(s.ws / "masks" / q.id);
      masks::WriteMaskPng(s.truth[kObjects[k]][v], s.ws / "masks" / file);
      entries.push_back({{"query", q.id}, {"image", s.view_names[v]}, {"file", file}, {"empty", false}});
    }
  }
  WriteFileAtomic(s.ws / "masks/manifest.json", nlohmann::json{{"format", "carf-masks"}, {"version", 1}, {"masks", entries}}.dump());
  fs::create_directories(s.ws / "pairs");
  std::string tsv = "view_a\tview_b\toverlap\tshared_points\toverlap_min\tjaccard\n";
  for (int v = 0; v < num_views; ++v) {
    for (int step : {1, 2}) {
      const int w = (v + step) % num_views;
      tsv += fmt::format("{}\t{}\t{}\t100\t{}\t0.5\n", s.view_names[std::min(v, w)], s.view_names[std::max(v, w)],
                         step == 1 ? 0.7 : 0.45, step == 1 ? 0.7 : 0.45);
    }
  }
  WriteFileAtomic(s.ws / "pairs/pairs.tsv", tsv);
  return s;
}

// The original-frame model that mask warps read (the same cameras: an
// identity warp) and the scene's exact object masks as carf_synth writes
// ground truth: DIR/instance_masks/<object>/<image>.png.
inline void AddOriginalModelAndTruth(const SceneWorkspace& s, const fs::path& truth_dir) {
  fs::create_directories(s.ws / "colmap/sparse/0");
  fs::copy(s.ws / "colmap/undistorted/sparse", s.ws / "colmap/sparse/0", fs::copy_options::recursive);
  for (const auto& [object, per_view] : s.truth) {
    for (size_t v = 0; v < per_view.size(); ++v) {
      const fs::path f = truth_dir / "instance_masks" / object / fs::path(s.view_names[v]).replace_extension(".png");
      fs::create_directories(f.parent_path());
      masks::WriteMaskPng(per_view[v], f);
    }
  }
}

}  // namespace carf::refer::testing
