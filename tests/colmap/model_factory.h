// Random but consistent COLMAP models for tests: one camera per camera model,
// images observing random 3D points, tracks matching the 2D points.
#pragma once

#include <random>

#include "carf/colmap/reconstruction.h"

namespace carf::colmap::testing {

// Plausible parameters for `model`: focal ~ 500, principal point at the centre,
// small distortion coefficients (so projection stays invertible).
inline std::vector<double> SampleParams(CameraModelId model, std::mt19937_64& rng, double w = 640,
                                        double h = 480) {
  std::uniform_real_distribution<double> small(-0.05, 0.05);
  std::uniform_real_distribution<double> focal(400, 700);
  const double f = focal(rng), f2 = focal(rng), cx = w / 2 + small(rng) * 100, cy = h / 2 + small(rng) * 100;
  switch (model) {
    case CameraModelId::kSimplePinhole: return {f, cx, cy};
    case CameraModelId::kPinhole: return {f, f2, cx, cy};
    case CameraModelId::kSimpleRadial: return {f, cx, cy, small(rng)};
    case CameraModelId::kRadial: return {f, cx, cy, small(rng), small(rng)};
    case CameraModelId::kOpenCV: return {f, f2, cx, cy, small(rng), small(rng), small(rng) / 10, small(rng) / 10};
    case CameraModelId::kOpenCVFisheye: return {f, f2, cx, cy, small(rng), small(rng), small(rng), small(rng)};
    case CameraModelId::kFullOpenCV:
      return {f, f2, cx, cy, small(rng), small(rng), small(rng) / 10, small(rng) / 10,
              small(rng), small(rng), small(rng), small(rng)};
    case CameraModelId::kFOV: return {f, f2, cx, cy, 0.8 + small(rng)};
    case CameraModelId::kSimpleRadialFisheye: return {f, cx, cy, small(rng)};
    case CameraModelId::kRadialFisheye: return {f, cx, cy, small(rng), small(rng)};
    case CameraModelId::kThinPrismFisheye:
      return {f, f2, cx, cy, small(rng), small(rng), small(rng) / 10, small(rng) / 10,
              small(rng), small(rng), small(rng) / 10, small(rng) / 10};
    default: return {};
  }
}

inline Reconstruction MakeRandomReconstruction(uint64_t seed, int num_images = 22, int num_points = 200) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Reconstruction rec;
  const auto models = AllCameraModelIds();
  for (size_t k = 0; k < models.size(); ++k) {
    Camera c;
    c.camera_id = static_cast<camera_t>(k + 1);
    c.model_id = models[k];
    c.width = 640;
    c.height = 480;
    c.params = SampleParams(models[k], rng);
    rec.cameras[c.camera_id] = c;
  }
  for (int i = 0; i < num_images; ++i) {
    Image im;
    im.image_id = static_cast<image_t>(i + 1);
    im.camera_id = static_cast<camera_t>(i % models.size() + 1);
    im.name = "frame_" + std::to_string(i) + ".jpg";
    im.cam_from_world_rotation =
        Eigen::Quaterniond(1.0, 0.1 * unit(rng), 0.1 * unit(rng), 0.1 * unit(rng)).normalized();
    im.cam_from_world_translation = Eigen::Vector3d(unit(rng), unit(rng), 5 + unit(rng));
    // A few 2D points without a 3D point, as COLMAP keeps all keypoints.
    for (int k = 0; k < 3; ++k) {
      Point2D p;
      p.xy = {320 + 300 * unit(rng), 240 + 200 * unit(rng)};
      im.points2D.push_back(p);
    }
    rec.images[im.image_id] = im;
  }
  for (int j = 0; j < num_points; ++j) {
    const point3D_t id = static_cast<point3D_t>(1000 + 7 * j);
    Point3D p;
    p.xyz = {unit(rng), unit(rng), unit(rng)};
    p.rgb = {static_cast<uint8_t>(j % 256), static_cast<uint8_t>((j * 7) % 256), static_cast<uint8_t>((j * 13) % 256)};
    p.error = 0.5 + 0.25 * unit(rng);
    const int len = 2 + j % 4;
    for (int t = 0; t < len; ++t) {
      const image_t image_id = static_cast<image_t>((j + 3 * t) % num_images + 1);
      bool seen = false;
      for (const auto& el : p.track) seen = seen || el.image_id == image_id;
      if (seen) continue;
      Image& im = rec.images[image_id];
      const Camera& cam = rec.cameras[im.camera_id];
      const Eigen::Vector3d xc = im.cam_from_world_rotation * p.xyz + im.cam_from_world_translation;
      Point2D obs;
      obs.xy = cam.ImgFromCam(xc.hnormalized()) + Eigen::Vector2d(0.3 * unit(rng), 0.3 * unit(rng));
      obs.point3D_id = id;
      im.points2D.push_back(obs);
      p.track.push_back({image_id, static_cast<point2D_t>(im.points2D.size() - 1)});
    }
    rec.points3D[id] = p;
  }
  return rec;
}

// Exact (tol = 0) or approximate equality of two models, with a message.
inline ::testing::AssertionResult ModelsEqual(const Reconstruction& a, const Reconstruction& b, double tol) {
  auto near = [tol](double x, double y) { return std::abs(x - y) <= tol * std::max(1.0, std::abs(x)); };
  if (a.cameras.size() != b.cameras.size()) return ::testing::AssertionFailure() << "camera count";
  for (const auto& [id, ca] : a.cameras) {
    auto it = b.cameras.find(id);
    if (it == b.cameras.end()) return ::testing::AssertionFailure() << "camera " << id << " missing";
    const Camera& cb = it->second;
    if (ca.model_id != cb.model_id || ca.width != cb.width || ca.height != cb.height ||
        ca.params.size() != cb.params.size())
      return ::testing::AssertionFailure() << "camera " << id << " differs";
    for (size_t k = 0; k < ca.params.size(); ++k)
      if (!near(ca.params[k], cb.params[k])) return ::testing::AssertionFailure() << "camera " << id << " param " << k;
  }
  if (a.images.size() != b.images.size()) return ::testing::AssertionFailure() << "image count";
  for (const auto& [id, ia] : a.images) {
    auto it = b.images.find(id);
    if (it == b.images.end()) return ::testing::AssertionFailure() << "image " << id << " missing";
    const Image& ib = it->second;
    if (ia.name != ib.name || ia.camera_id != ib.camera_id || ia.points2D.size() != ib.points2D.size())
      return ::testing::AssertionFailure() << "image " << id << " differs";
    if (!near(ia.cam_from_world_rotation.w(), ib.cam_from_world_rotation.w()) ||
        !near(ia.cam_from_world_rotation.x(), ib.cam_from_world_rotation.x()) ||
        !near(ia.cam_from_world_rotation.y(), ib.cam_from_world_rotation.y()) ||
        !near(ia.cam_from_world_rotation.z(), ib.cam_from_world_rotation.z()))
      return ::testing::AssertionFailure() << "image " << id << " rotation";
    for (int k = 0; k < 3; ++k)
      if (!near(ia.cam_from_world_translation[k], ib.cam_from_world_translation[k]))
        return ::testing::AssertionFailure() << "image " << id << " translation";
    for (size_t k = 0; k < ia.points2D.size(); ++k) {
      if (!near(ia.points2D[k].xy.x(), ib.points2D[k].xy.x()) || !near(ia.points2D[k].xy.y(), ib.points2D[k].xy.y()) ||
          ia.points2D[k].point3D_id != ib.points2D[k].point3D_id)
        return ::testing::AssertionFailure() << "image " << id << " point2D " << k;
    }
  }
  if (a.points3D.size() != b.points3D.size()) return ::testing::AssertionFailure() << "point count";
  for (const auto& [id, pa] : a.points3D) {
    auto it = b.points3D.find(id);
    if (it == b.points3D.end()) return ::testing::AssertionFailure() << "point " << id << " missing";
    const Point3D& pb = it->second;
    for (int k = 0; k < 3; ++k)
      if (!near(pa.xyz[k], pb.xyz[k]) || pa.rgb[k] != pb.rgb[k]) return ::testing::AssertionFailure() << "point " << id;
    if (!near(pa.error, pb.error)) return ::testing::AssertionFailure() << "point " << id << " error";
    if (pa.track.size() != pb.track.size()) return ::testing::AssertionFailure() << "point " << id << " track";
    for (size_t k = 0; k < pa.track.size(); ++k)
      if (pa.track[k].image_id != pb.track[k].image_id || pa.track[k].point2D_idx != pb.track[k].point2D_idx)
        return ::testing::AssertionFailure() << "point " << id << " track element " << k;
  }
  return ::testing::AssertionSuccess();
}

}  // namespace carf::colmap::testing
