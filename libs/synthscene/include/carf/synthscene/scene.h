// A synthetic table-top scene: the room, the table, one area light and the
// objects on the table with the attributes that referring expressions name.
//
// World frame: metric, +Z up, floor at z = 0, table centred on the Z axis.
// Pure data; generation is in scene_generator.h, rendering in ray_tracer.h.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "carf/synthscene/primitives.h"

namespace carf::synth {

// Attribute vocabularies. Names are the words used in expressions and in
// ground_truth/scene.json; the order of each list is part of the format.
enum class Colour { kRed, kOrange, kYellow, kGreen, kBlue, kPurple, kWhite, kBlack };
enum class Pattern { kPlain, kStriped, kCheckered, kDotted };
enum class SizeClass { kSmall, kMedium, kLarge };
enum class Material { kMatte, kGlossy };

inline constexpr int kNumShapes = 5;
inline constexpr int kNumColours = 8;
inline constexpr int kNumPatterns = 4;
inline constexpr int kNumSizes = 3;
inline constexpr int kNumMaterials = 2;

const char* ShapeName(ShapeKind s);      // "sphere", "box", "cylinder", "cone", "torus"
const char* ColourName(Colour c);        // "red", ...
const char* PatternName(Pattern p);      // "plain", "striped", "checkered", "dotted"
const char* SizeName(SizeClass s);       // "small", "medium", "large"
const char* MaterialName(Material m);    // "matte", "glossy"
// Nouns a person would use for a shape; the first is the canonical one.
const std::vector<std::string>& ShapeNouns(ShapeKind s);
// Linear-RGB albedo of a colour, and the secondary colour of its patterns.
Eigen::Vector3d ColourAlbedo(Colour c);
Eigen::Vector3d PatternSecondAlbedo(Colour c);

struct SceneObject {
  std::string id;  // "obj00", ...: the target names in queries.txt
  Primitive shape;
  Colour colour = Colour::kRed;
  Pattern pattern = Pattern::kPlain;
  SizeClass size = SizeClass::kMedium;
  Material material = Material::kMatte;
  // Pattern period in metres (stripes, checks, dot spacing).
  double pattern_scale = 0.03;

  double Height() const { return shape.Height(); }
  double Volume() const { return shape.Volume(); }
  // Centre of the footprint on the table plane (x, y).
  Eigen::Vector2d Footprint() const { return shape.base.head<2>(); }
};

struct Table {
  Eigen::Vector2d half_size{0.6, 0.4};  // half extents of the top (x, y), metres
  double top_height = 0.75;             // z of the top surface
  double thickness = 0.04;
  double leg_half_width = 0.03;
};

struct AreaLight {
  Eigen::Vector3d centre{0.9, -0.7, 2.3};
  double radius = 0.25;     // spherical emitter: soft shadow width
  double intensity = 1.4;   // irradiance scale at the table centre
};

struct Scene {
  uint64_t seed = 0;
  Eigen::Vector3d room{2.6, 2.6, 2.8};  // half_x, half_y, height
  Table table;
  AreaLight light;
  double ambient = 0.25;
  uint64_t texture_seed = 0;  // drives every procedural texture
  std::vector<SceneObject> objects;

  // The table top and legs as boxes (for rendering and shadows).
  std::vector<Primitive> TablePrimitives() const;
  // Index of an object by id, or -1.
  int FindObject(const std::string& id) const;
};

}  // namespace carf::synth
