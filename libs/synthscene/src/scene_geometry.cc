#include "carf/synthscene/scene_geometry.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/synthscene/scene.h"

namespace carf::synth {

namespace {

using nlohmann::json;

double Number(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number()) ThrowInput("{}: no number '{}'", where, key);
  const double v = j[key].get<double>();
  if (!std::isfinite(v)) ThrowInput("{}: '{}' is not finite", where, key);
  return v;
}

double Positive(const json& j, const char* key, const std::string& where) {
  const double v = Number(j, key, where);
  if (!(v > 0)) ThrowInput("{}: '{}' must be > 0, got {}", where, key, v);
  return v;
}

ShapeKind KindOf(const std::string& name, const std::string& where) {
  for (ShapeKind k : {ShapeKind::kSphere, ShapeKind::kBox, ShapeKind::kCylinder, ShapeKind::kCone, ShapeKind::kTorus}) {
    if (name == ShapeName(k)) return k;
  }
  ThrowInput("{}: unknown shape '{}'", where, name);
}

// The dims keys of each shape, in Primitive::dims order (DimsJson in synth_scene_writer.cc).
Eigen::Vector3d Dims(ShapeKind kind, const json& d, const std::string& where) {
  switch (kind) {
    case ShapeKind::kSphere: return {Positive(d, "radius", where), 0, 0};
    case ShapeKind::kBox: return {Positive(d, "half_x", where), Positive(d, "half_y", where), Positive(d, "half_z", where)};
    case ShapeKind::kCylinder: return {Positive(d, "radius", where), Positive(d, "height", where), 0};
    case ShapeKind::kCone: return {Positive(d, "base_radius", where), Positive(d, "height", where), 0};
    case ShapeKind::kTorus: return {Positive(d, "major_radius", where), Positive(d, "minor_radius", where), 0};
  }
  return Eigen::Vector3d::Zero();
}

}  // namespace

std::vector<SceneShape> ReadSceneShapes(const std::filesystem::path& scene_json) {
  const json scene = ReadJsonFile(scene_json);
  const std::string file = scene_json.string();
  if (!scene.is_object() || scene.value("format", "") != "carf-synth-scene") ThrowInput("{}: not a carf-synth-scene file", file);
  if (!scene.contains("objects") || !scene["objects"].is_array()) ThrowInput("{}: no 'objects' list", file);
  std::vector<SceneShape> shapes;
  for (const json& o : scene["objects"]) {
    const std::string where = fmt::format("{}: object {}", file, shapes.size());
    if (!o.is_object() || !o.contains("id") || !o["id"].is_string()) ThrowInput("{}: no string 'id'", where);
    SceneShape s;
    s.id = o["id"].get<std::string>();
    const std::string named = fmt::format("{}: object '{}'", file, s.id);
    s.label = o.contains("label") && o["label"].is_number_integer() ? o["label"].get<int>() : static_cast<int>(shapes.size()) + 1;
    if (!o.contains("shape") || !o["shape"].is_string()) ThrowInput("{}: no string 'shape'", named);
    s.shape.kind = KindOf(o["shape"].get<std::string>(), named);
    if (!o.contains("base") || !o["base"].is_array() || o["base"].size() != 3) ThrowInput("{}: 'base' is not [x, y, z]", named);
    for (int k = 0; k < 3; ++k) {
      if (!o["base"][k].is_number()) ThrowInput("{}: 'base' is not [x, y, z]", named);
      s.shape.base[k] = o["base"][k].get<double>();
    }
    if (!s.shape.base.allFinite()) ThrowInput("{}: 'base' is not finite", named);
    s.shape.yaw = Number(o, "yaw", named);
    if (!o.contains("dims") || !o["dims"].is_object()) ThrowInput("{}: no 'dims' object", named);
    s.shape.dims = Dims(s.shape.kind, o["dims"], named + " dims");
    shapes.push_back(std::move(s));
  }
  return shapes;
}

}  // namespace carf::synth
