// Helpers for the carf_sfm end-to-end tests.
#pragma once

#include <map>
#include <random>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/fingerprint.h"
#include "testing/test_util.h"

namespace carf::testing {

// Every file below `root` with its content fingerprint: equal snapshots mean
// nothing was written, removed or changed.
inline std::map<std::string, std::string> Snapshot(const fs::path& root) {
  std::map<std::string, std::string> out;
  if (!fs::exists(root)) return out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string rel = fs::relative(e.path(), root).string();
    out[rel] = e.is_regular_file() ? FingerprintFile(e.path()) : "<dir>";
  }
  return out;
}

// A workspace that already holds results, to check failures leave it intact.
inline void MakeExistingWorkspace(const fs::path& ws) {
  fs::create_directories(ws / "colmap" / "sparse" / "0");
  WriteFileAtomic(ws / "workspace.json",
                  R"({"format": "carf-workspace", "version": 1, "stages": {"sfm": {"status": "done"}}})");
  WriteFileAtomic(ws / "colmap" / "sparse" / "0" / "cameras.bin", "previous results");
}

inline std::string CarfSfm() { return Quote(BinDir() / "carf_sfm"); }

inline void WriteNoiseImage(const fs::path& path, int w, int h, uint64_t seed) {
  std::mt19937_64 rng(seed);
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) m.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(rng() & 0xff);
  fs::create_directories(path.parent_path());
  cv::imwrite(path.string(), m);
}

// A small COLMAP project: `n` images of w x h, one camera of `model` with
// `params`, points projected into every image.
inline colmap::Reconstruction MakeProject(const fs::path& dir, colmap::CameraModelId model,
                                          std::vector<double> params, colmap::ModelFormat format,
                                          const fs::path& model_subdir, int n = 3, int w = 160, int h = 120) {
  using namespace carf::colmap;
  Reconstruction rec;
  Camera cam;
  cam.camera_id = 1;
  cam.model_id = model;
  cam.width = w;
  cam.height = h;
  cam.params = std::move(params);
  rec.cameras[1] = cam;
  for (int i = 0; i < n; ++i) {
    Image im;
    im.image_id = static_cast<image_t>(i + 1);
    im.camera_id = 1;
    im.name = "img_" + std::to_string(i) + ".png";
    im.cam_from_world_translation = Eigen::Vector3d(0.2 * i, 0, 4);
    rec.images[im.image_id] = im;
    WriteNoiseImage(dir / "images" / im.name, w, h, 100 + i);
  }
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  for (point3D_t id = 1; id <= 20; ++id) {
    Point3D p;
    p.xyz = {unit(rng), unit(rng), unit(rng)};
    p.error = 0.0;
    for (auto& [iid, im] : rec.images) {
      const Eigen::Vector3d xc = im.cam_from_world_rotation * p.xyz + im.cam_from_world_translation;
      Point2D obs;
      obs.xy = cam.ImgFromCam(xc.hnormalized());
      obs.point3D_id = id;
      im.points2D.push_back(obs);
      p.track.push_back({iid, static_cast<point2D_t>(im.points2D.size() - 1)});
    }
    rec.points3D[id] = p;
  }
  WriteReconstruction(rec, dir / model_subdir, format);
  return rec;
}

}  // namespace carf::testing
