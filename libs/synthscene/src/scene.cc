#include "carf/synthscene/scene.h"

namespace carf::synth {

const char* ShapeName(ShapeKind s) {
  switch (s) {
    case ShapeKind::kSphere: return "sphere";
    case ShapeKind::kBox: return "box";
    case ShapeKind::kCylinder: return "cylinder";
    case ShapeKind::kCone: return "cone";
    case ShapeKind::kTorus: return "torus";
  }
  return "?";
}

const char* ColourName(Colour c) {
  static const char* kNames[] = {"red", "orange", "yellow", "green", "blue", "purple", "white", "black"};
  return kNames[static_cast<int>(c)];
}

const char* PatternName(Pattern p) {
  static const char* kNames[] = {"plain", "striped", "checkered", "dotted"};
  return kNames[static_cast<int>(p)];
}

const char* SizeName(SizeClass s) {
  static const char* kNames[] = {"small", "medium", "large"};
  return kNames[static_cast<int>(s)];
}

const char* MaterialName(Material m) { return m == Material::kMatte ? "matte" : "glossy"; }

const std::vector<std::string>& ShapeNouns(ShapeKind s) {
  static const std::vector<std::string> kSphere = {"sphere", "ball"};
  static const std::vector<std::string> kBox = {"box", "block"};
  static const std::vector<std::string> kCylinder = {"cylinder", "can"};
  static const std::vector<std::string> kCone = {"cone"};
  static const std::vector<std::string> kTorus = {"torus", "ring", "donut"};
  switch (s) {
    case ShapeKind::kSphere: return kSphere;
    case ShapeKind::kBox: return kBox;
    case ShapeKind::kCylinder: return kCylinder;
    case ShapeKind::kCone: return kCone;
    case ShapeKind::kTorus: return kTorus;
  }
  return kSphere;
}

Eigen::Vector3d ColourAlbedo(Colour c) {
  switch (c) {
    case Colour::kRed: return {0.75, 0.06, 0.05};
    case Colour::kOrange: return {0.85, 0.30, 0.03};
    case Colour::kYellow: return {0.85, 0.72, 0.05};
    case Colour::kGreen: return {0.08, 0.50, 0.10};
    case Colour::kBlue: return {0.05, 0.15, 0.75};
    case Colour::kPurple: return {0.38, 0.08, 0.55};
    case Colour::kWhite: return {0.85, 0.85, 0.82};
    case Colour::kBlack: return {0.03, 0.03, 0.035};
  }
  return {0.5, 0.5, 0.5};
}

Eigen::Vector3d PatternSecondAlbedo(Colour c) {
  // Light colours carry dark patterns and vice versa, so patterns stay visible.
  if (c == Colour::kWhite || c == Colour::kYellow) return {0.06, 0.06, 0.07};
  return {0.88, 0.88, 0.86};
}

std::vector<Primitive> Scene::TablePrimitives() const {
  std::vector<Primitive> prims;
  Primitive top;
  top.kind = ShapeKind::kBox;
  top.base = Eigen::Vector3d(0, 0, table.top_height - table.thickness);
  top.dims = Eigen::Vector3d(table.half_size.x(), table.half_size.y(), 0.5 * table.thickness);
  prims.push_back(top);
  const double leg_h = table.top_height - table.thickness;
  for (int sx : {-1, 1}) {
    for (int sy : {-1, 1}) {
      Primitive leg;
      leg.kind = ShapeKind::kBox;
      leg.base = Eigen::Vector3d(sx * (table.half_size.x() - 0.08), sy * (table.half_size.y() - 0.08), 0.0);
      leg.dims = Eigen::Vector3d(table.leg_half_width, table.leg_half_width, 0.5 * leg_h);
      prims.push_back(leg);
    }
  }
  return prims;
}

int Scene::FindObject(const std::string& id) const {
  for (size_t i = 0; i < objects.size(); ++i) {
    if (objects[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace carf::synth
