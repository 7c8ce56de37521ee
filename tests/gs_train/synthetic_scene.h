// A tiny synthetic scene for the pretraining tests: known Gaussians rendered by the
// CPU rasterizer from cameras on a ring around the origin.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "carf/colmap/reconstruction.h"
#include "carf/fitting/random.h"
#include "carf/fitting/training_views.h"
#include "carf/splat/gaussians.h"
#include "carf/splat/rasterizer.h"

namespace carf::gs_train::testing {

struct SyntheticScene {
  splat::GaussianSet truth;
  std::vector<splat::RasterCamera> cameras;
  std::vector<fitting::ViewImage> images;
  colmap::Reconstruction model;  // cameras, images (names view_XX.png) and noisy points
};

inline splat::RasterCamera LookAtCamera(const Eigen::Vector3d& center, int width, int height, double focal) {
  const Eigen::Vector3d z = (-center).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d(0, 1, 0)).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  const Eigen::Vector3d t = -r * center;
  splat::RasterCamera cam;
  cam.width = width;
  cam.height = height;
  cam.fx = cam.fy = focal;
  cam.cx = width / 2.0;
  cam.cy = height / 2.0;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) cam.cam_from_world_rotation[i * 3 + j] = r(i, j);
    cam.cam_from_world_translation[i] = t[i];
  }
  return cam;
}

inline fitting::ViewImage Render(const splat::GaussianSet& g, const splat::RasterCamera& cam) {
  splat::RasterContext<float> ctx;
  splat::RasterOutput<float> out;
  splat::RasterizeForward(splat::ShInputs(g), cam, splat::RasterOptions{}, &ctx, &out);
  fitting::ViewImage img;
  img.width = cam.width;
  img.height = cam.height;
  img.rgb = out.image;
  for (float& v : img.rgb) v = std::round(std::clamp(v, 0.0f, 1.0f) * 255.0f) / 255.0f;  // as if read from a PNG
  return img;
}

inline SyntheticScene MakeSyntheticScene(int num_views = 8, int num_gaussians = 80, int width = 48, int height = 36,
                                         uint64_t seed = 7) {
  SyntheticScene s;
  fitting::Rng rng(seed);
  splat::GaussianSet& g = s.truth;
  g.sh_degree = 0;
  g.Resize(num_gaussians);
  for (int i = 0; i < num_gaussians; ++i) {
    for (int a = 0; a < 3; ++a) {
      g.means[i * 3 + a] = static_cast<float>(2 * fitting::Uniform01(rng) - 1) * 0.8f;
      g.log_scales[i * 3 + a] = static_cast<float>(std::log(0.08 + 0.12 * fitting::Uniform01(rng)));
      g.sh[i * 3 + a] = static_cast<float>((fitting::Uniform01(rng) - 0.5) / 0.28209479177387814);
    }
    g.logit_opacities[i] = 2.0f;
  }
  const colmap::camera_t cam_id = 1;
  s.model.cameras.emplace(cam_id, colmap::Camera::Pinhole(cam_id, width, height, 40, 40, width / 2.0, height / 2.0));
  for (int v = 0; v < num_views; ++v) {
    const double theta = 2 * M_PI * v / num_views;
    const Eigen::Vector3d c(3.5 * std::cos(theta), 0.6 * std::sin(3 * theta), 3.5 * std::sin(theta));
    const splat::RasterCamera cam = LookAtCamera(c, width, height, 40);
    s.cameras.push_back(cam);
    s.images.push_back(Render(g, cam));
    colmap::Image image;
    image.image_id = static_cast<colmap::image_t>(v + 1);
    image.camera_id = cam_id;
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02d.png", v);
    image.name = name;
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = cam.cam_from_world_rotation[i * 3 + j];
    }
    image.cam_from_world_rotation = Eigen::Quaterniond(r).normalized();
    image.cam_from_world_translation =
        Eigen::Vector3d(cam.cam_from_world_translation[0], cam.cam_from_world_translation[1],
                        cam.cam_from_world_translation[2]);
    s.model.images.emplace(image.image_id, image);
  }
  // Sparse points: a few per true Gaussian, jittered, with its colour.
  colmap::point3D_t pid = 1;
  for (int i = 0; i < num_gaussians; ++i) {
    for (int k = 0; k < 3; ++k) {
      colmap::Point3D p;
      for (int a = 0; a < 3; ++a) {
        p.xyz[a] = g.means[i * 3 + a] + 0.05 * (2 * fitting::Uniform01(rng) - 1);
        const double rgb = std::clamp(g.sh[i * 3 + a] * 0.28209479177387814 + 0.5, 0.0, 1.0);
        p.rgb[a] = static_cast<uint8_t>(std::lround(rgb * 255));
      }
      s.model.points3D.emplace(pid++, p);
    }
  }
  return s;
}

}  // namespace carf::gs_train::testing
