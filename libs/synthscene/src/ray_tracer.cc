#include "carf/synthscene/ray_tracer.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"
#include "carf/synthscene/random.h"
#include "carf/synthscene/texture.h"

namespace carf::synth {

using Eigen::Vector3d;

void RenderOptions::Check() const {
  if (shadow_samples < 1 || shadow_samples > 256) ThrowInput("--shadow-samples must be in [1, 256], got {}", shadow_samples);
  if (supersample < 1 || supersample > 8) ThrowInput("supersample must be in [1, 8], got {}", supersample);
}

Ray CameraRay(const View& view, const PinholeIntrinsics& k, double x, double y) {
  const Vector3d dir_cam((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
  Ray ray;
  ray.origin = view.Centre();
  ray.direction = (view.cam_from_world_rotation.transpose() * dir_cam).normalized();
  return ray;
}

TracingGeometry::TracingGeometry(const Scene& scene) {
  for (const SceneObject& obj : scene.objects) objects.emplace_back(obj.shape);
  for (const Primitive& p : scene.TablePrimitives()) table.emplace_back(p);
}

bool TraceFirstHit(const Scene& scene, const TracingGeometry& geometry, const Ray& ray, SceneHit* hit) {
  double t_room = 0.0;
  int face = 0;
  Vector3d n_room;
  if (!IntersectRoomInterior(scene.room, ray, &t_room, &face, &n_room)) return false;
  hit->t = t_room;
  hit->object = -1;
  hit->surface = 2 + face;
  hit->normal = n_room;
  SurfaceHit s;
  for (size_t i = 0; i < geometry.objects.size(); ++i) {
    if (Intersect(geometry.objects[i], ray, 1e-9, hit->t, &s)) {
      hit->t = s.t;
      hit->object = static_cast<int>(i);
      hit->normal = s.normal_world;
      hit->point_local = s.point_local;
    }
  }
  for (size_t i = 0; i < geometry.table.size(); ++i) {
    if (Intersect(geometry.table[i], ray, 1e-9, hit->t, &s)) {
      hit->t = s.t;
      hit->object = -1;
      // Only the top face of the top slab shows the terrazzo.
      hit->surface = (i == 0 && s.normal_world.z() > 0.5) ? 0 : 1;
      hit->normal = s.normal_world;
      hit->point_local = s.point_local;
    }
  }
  hit->point = ray.origin + hit->t * ray.direction;
  return true;
}

namespace {

// True when something blocks the segment from `p` towards `dir` within `dist`.
// The room cannot occlude (the light is inside it), so only objects and the
// table are tested.
bool Occluded(const TracingGeometry& geometry, const Vector3d& p, const Vector3d& dir, double dist) {
  Ray ray{p, dir};
  SurfaceHit s;
  for (const PreparedPrimitive& prim : geometry.objects) {
    if (Intersect(prim, ray, 1e-7, dist, &s)) return true;
  }
  for (const PreparedPrimitive& prim : geometry.table) {
    if (Intersect(prim, ray, 1e-7, dist, &s)) return true;
  }
  return false;
}

Vector3d Albedo(const Scene& scene, const SceneHit& hit) {
  if (hit.object >= 0) return ObjectAlbedo(scene.texture_seed, scene.objects[hit.object], hit.point_local);
  if (hit.surface == 0) return TableTopAlbedo(scene.texture_seed, hit.point.head<2>());
  if (hit.surface == 1) return TableSideAlbedo(scene.texture_seed, hit.point);
  if (hit.surface == 2) return FloorAlbedo(scene.texture_seed, hit.point.head<2>());
  return WallAlbedo(scene.texture_seed, hit.surface - 2, hit.point);
}

// Radiance leaving `hit` towards the camera (linear RGB).
Vector3d Shade(const Scene& scene, const TracingGeometry& geometry, const SceneHit& hit,
               const Vector3d& view_dir, int shadow_samples, uint64_t sample_key) {
  const Vector3d albedo = Albedo(scene, hit);
  const Vector3d p = hit.point + 1e-6 * hit.normal;
  const Vector3d to_light = scene.light.centre - p;
  const double light_dist = to_light.norm();
  const Vector3d l_axis = to_light / light_dist;
  // Sample the light's disc facing the point; stratified in radius and angle
  // (a golden-angle spiral, rotated by a per-sample hash).
  const Vector3d helper = std::abs(l_axis.z()) < 0.9 ? Vector3d::UnitZ() : Vector3d::UnitX();
  const Vector3d e1 = l_axis.cross(helper).normalized();
  const Vector3d e2 = l_axis.cross(e1);
  const double rot = 2.0 * M_PI * HashUnit(sample_key, 1);
  const double jitter = HashUnit(sample_key, 2);
  double visible = 0.0;
  double cos_sum = 0.0;
  for (int s = 0; s < shadow_samples; ++s) {
    const double r = scene.light.radius * std::sqrt((s + jitter) / shadow_samples);
    const double a = rot + 2.399963229728653 * s;
    const Vector3d q = scene.light.centre + r * (std::cos(a) * e1 + std::sin(a) * e2);
    Vector3d d = q - p;
    const double dist = d.norm();
    d /= dist;
    const double cos_term = hit.normal.dot(d);
    if (cos_term <= 0.0) continue;
    if (!Occluded(geometry, p, d, dist)) {
      visible += 1.0;
      cos_sum += cos_term;
    }
  }
  const double frac = visible / shadow_samples;
  const double mean_cos = visible > 0 ? cos_sum / visible : 0.0;
  // Inverse-square falloff normalised at the table centre.
  const double ref = (scene.light.centre - Vector3d(0, 0, scene.table.top_height)).squaredNorm();
  const double irradiance = scene.light.intensity * frac * mean_cos * ref / (light_dist * light_dist);
  Vector3d colour = albedo * (scene.ambient + irradiance);
  if (hit.object >= 0 && scene.objects[hit.object].material == Material::kGlossy && frac > 0.0) {
    const Vector3d h = (l_axis - view_dir).normalized();
    const double spec = std::pow(std::max(0.0, hit.normal.dot(h)), 60.0);
    colour += Vector3d::Constant(0.5 * spec * frac * scene.light.intensity);
  }
  return colour;
}

uint8_t EncodeSrgb(double linear) {
  const double c = std::clamp(linear, 0.0, 1.0);
  const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
  return static_cast<uint8_t>(std::lround(s * 255.0));
}

}  // namespace

RenderedView RenderView(const Scene& scene, const View& view, const PinholeIntrinsics& k,
                        const RenderOptions& options, int view_index) {
  options.Check();
  RenderedView out;
  out.bgr = cv::Mat(k.height, k.width, CV_8UC3);
  out.instance = cv::Mat(k.height, k.width, CV_8UC1);
  const TracingGeometry geometry(scene);
  const int ss = options.supersample;
  const uint64_t view_key = HashKeys(scene.texture_seed, 0x5A4D, static_cast<uint64_t>(view_index));
  // One task per image row: every pixel of the row is independent and writes
  // only its own output bytes, so rows need no synchronisation.
  ThreadPool::Global().ParallelFor(0, k.height, [&](std::ptrdiff_t row) {
    const int y = static_cast<int>(row);
    uint8_t* bgr = out.bgr.ptr<uint8_t>(y);
    uint8_t* inst = out.instance.ptr<uint8_t>(y);
    for (int x = 0; x < k.width; ++x) {
      SceneHit hit;
      const Ray centre_ray = CameraRay(view, k, x + 0.5, y + 0.5);
      inst[x] = TraceFirstHit(scene, geometry, centre_ray, &hit) ? static_cast<uint8_t>(hit.object + 1) : 0;
      Vector3d sum = Vector3d::Zero();
      for (int sy = 0; sy < ss; ++sy) {
        for (int sx = 0; sx < ss; ++sx) {
          const Ray ray = CameraRay(view, k, x + (sx + 0.5) / ss, y + (sy + 0.5) / ss);
          if (!TraceFirstHit(scene, geometry, ray, &hit)) continue;
          const uint64_t key = HashKeys(view_key, static_cast<uint64_t>(y), static_cast<uint64_t>(x),
                                        static_cast<uint64_t>(sy * ss + sx));
          sum += Shade(scene, geometry, hit, ray.direction, options.shadow_samples, key);
        }
      }
      sum /= static_cast<double>(ss * ss);
      bgr[3 * x + 0] = EncodeSrgb(sum.z());
      bgr[3 * x + 1] = EncodeSrgb(sum.y());
      bgr[3 * x + 2] = EncodeSrgb(sum.x());
    }
  });
  return out;
}

}  // namespace carf::synth
