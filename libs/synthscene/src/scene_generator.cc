#include "carf/synthscene/scene_generator.h"

#include <cmath>
#include <vector>

#include "carf/core/error.h"
#include "carf/synthscene/random.h"

namespace carf::synth {

using Eigen::Vector3d;

void SceneOptions::Check() const {
  if (num_objects < 2 || num_objects > 12) ThrowInput("--objects must be in [2, 12], got {}", num_objects);
  if (!(repeat_shape_probability >= 0.0 && repeat_shape_probability <= 1.0) ||
      !(repeat_colour_probability >= 0.0 && repeat_colour_probability <= 1.0)) {
    ThrowInput("repeat probabilities must be in [0, 1]");
  }
  if (!(min_gap >= 0.0)) ThrowInput("min_gap must be >= 0");
}

namespace {

double SizeScale(SizeClass s) {
  switch (s) {
    case SizeClass::kSmall: return 0.72;
    case SizeClass::kMedium: return 1.0;
    case SizeClass::kLarge: return 1.38;
  }
  return 1.0;
}

Vector3d ShapeDims(ShapeKind kind, double scale, Rng& rng) {
  auto jitter = [&]() { return scale * rng.Uniform(0.94, 1.06); };
  switch (kind) {
    case ShapeKind::kSphere: return {0.052 * jitter(), 0, 0};
    case ShapeKind::kBox: return {rng.Uniform(0.045, 0.065) * jitter(), rng.Uniform(0.038, 0.055) * jitter(),
                                  rng.Uniform(0.035, 0.06) * jitter()};
    case ShapeKind::kCylinder: return {0.038 * jitter(), rng.Uniform(0.10, 0.15) * jitter(), 0};
    case ShapeKind::kCone: return {0.052 * jitter(), rng.Uniform(0.11, 0.15) * jitter(), 0};
    case ShapeKind::kTorus: return {0.058 * jitter(), 0.021 * jitter(), 0};
  }
  return {0.05, 0, 0};
}

}  // namespace

Scene GenerateScene(const SceneOptions& options, uint64_t seed, int attempt) {
  options.Check();
  Rng rng(HashKeys(seed, 0x5CE4E, static_cast<uint64_t>(attempt)));
  Scene scene;
  scene.seed = seed;
  scene.texture_seed = HashKeys(seed, 0x7E47);
  scene.light.centre = Vector3d(rng.Uniform(0.5, 1.1), rng.Uniform(-1.0, -0.5), rng.Uniform(2.1, 2.4));

  // Placement area: the table top minus a margin so nothing overhangs.
  const double ax = scene.table.half_size.x() - 0.10;
  const double ay = scene.table.half_size.y() - 0.09;

  for (int placed_tries = 0; placed_tries < 200; ++placed_tries) {
    scene.objects.clear();
    bool ok = true;
    for (int i = 0; i < options.num_objects && ok; ++i) {
      SceneObject obj;
      obj.id = fmt::format("obj{:02d}", i);
      ShapeKind shape = static_cast<ShapeKind>(rng.UniformInt(0, kNumShapes - 1));
      Colour colour = static_cast<Colour>(rng.UniformInt(0, kNumColours - 1));
      if (!scene.objects.empty() && rng.Bernoulli(options.repeat_shape_probability)) {
        const SceneObject& other = scene.objects[rng.UniformInt(0, static_cast<int>(scene.objects.size()) - 1)];
        shape = other.shape.kind;
        while (colour == other.colour) colour = static_cast<Colour>(rng.UniformInt(0, kNumColours - 1));
      } else if (!scene.objects.empty() && rng.Bernoulli(options.repeat_colour_probability)) {
        const SceneObject& other = scene.objects[rng.UniformInt(0, static_cast<int>(scene.objects.size()) - 1)];
        colour = other.colour;
        while (shape == other.shape.kind) shape = static_cast<ShapeKind>(rng.UniformInt(0, kNumShapes - 1));
      }
      obj.colour = colour;
      obj.pattern = static_cast<Pattern>(rng.Categorical({0.4, 0.2, 0.2, 0.2}));
      obj.size = static_cast<SizeClass>(rng.UniformInt(0, kNumSizes - 1));
      obj.material = rng.Bernoulli(0.35) ? Material::kGlossy : Material::kMatte;
      obj.shape.kind = shape;
      obj.shape.dims = ShapeDims(shape, SizeScale(obj.size), rng);
      obj.shape.yaw = rng.Uniform(0.0, 2.0 * M_PI);
      obj.pattern_scale = (obj.pattern == Pattern::kStriped ? obj.shape.Height() / 5.0
                                                            : 0.026 * SizeScale(obj.size));
      // Rejection-sample a free spot on the table.
      bool placed = false;
      const double r = obj.shape.FootprintRadius();
      for (int tries = 0; tries < 300 && !placed; ++tries) {
        const double x = rng.Uniform(-ax + r, ax - r);
        const double y = rng.Uniform(-ay + r, ay - r);
        placed = true;
        for (const SceneObject& other : scene.objects) {
          const double gap = std::hypot(x - other.shape.base.x(), y - other.shape.base.y()) - r -
                             other.shape.FootprintRadius();
          if (gap < options.min_gap) {
            placed = false;
            break;
          }
        }
        if (placed) obj.shape.base = Vector3d(x, y, scene.table.top_height);
      }
      if (!placed) ok = false;
      scene.objects.push_back(obj);
    }
    if (ok) return scene;
  }
  ThrowInput("cannot place {} objects on the table without overlaps; use fewer objects", options.num_objects);
}

}  // namespace carf::synth
