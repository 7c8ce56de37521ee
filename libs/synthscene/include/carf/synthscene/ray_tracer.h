// An analytic ray tracer for the synthetic scenes, independent of the
// Gaussian rasterizer so the benchmark does not favour our own model family.
//
// Shading: Lambert with an ambient term and one spherical area light whose
// visibility is estimated with `shadow_samples` stratified shadow rays (soft
// shadows); glossy objects add a Blinn-Phong highlight. Each pixel averages a
// 2x2 grid of sub-samples at (x + 0.25|0.75, y + 0.25|0.75) in linear RGB and
// is stored sRGB-encoded.
//
// The instance map uses one ray through the pixel centre (x + 0.5, y + 0.5),
// COLMAP's convention, so a pixel belongs to an object exactly when the
// centre ray's first hit is that object: label = object index + 1, 0 for
// the table, floor and walls.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "carf/synthscene/camera_rig.h"
#include "carf/synthscene/primitives.h"
#include "carf/synthscene/scene.h"

namespace carf::synth {

struct RenderOptions {
  int shadow_samples = 8;  // shadow rays per sub-sample (>= 1)
  int supersample = 2;     // sub-samples per pixel side (2 = 2x2)

  void Check() const;  // throws InputError
};

struct RenderedView {
  cv::Mat bgr;       // CV_8UC3, OpenCV's channel order, sRGB
  cv::Mat instance;  // CV_8UC1, 0 = background, k + 1 = scene.objects[k]
};

// What a ray hits first. object = index into scene.objects, or -1 for the
// table (surface 0: top, 1: sides and legs) and the room (surface 2 + face).
struct SceneHit {
  double t = 0.0;
  int object = -1;
  int surface = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d point_local = Eigen::Vector3d::Zero();
};

// The scene's primitives prepared for tracing: objects[k] is
// scene.objects[k].shape, table[0] is the top slab, then the legs.
struct TracingGeometry {
  explicit TracingGeometry(const Scene& scene);
  std::vector<PreparedPrimitive> objects;
  std::vector<PreparedPrimitive> table;
};

// The first surface along the ray (the room encloses everything, so a ray
// from inside always hits something).
bool TraceFirstHit(const Scene& scene, const TracingGeometry& geometry, const Ray& ray, SceneHit* hit);

// The ray through image point (x, y) (pixel units, COLMAP convention).
Ray CameraRay(const View& view, const PinholeIntrinsics& k, double x, double y);

// Renders one view; rows run in parallel on carf::ThreadPool::Global().
// Shadow-sample jitter is a pure function of (scene seed, view_index, pixel,
// sample), so the result does not depend on the number of threads.
RenderedView RenderView(const Scene& scene, const View& view, const PinholeIntrinsics& k,
                        const RenderOptions& options, int view_index);

}  // namespace carf::synth
