#include "carf/synthscene/expressions.h"

#include <set>

#include <gtest/gtest.h>

#include "carf/synthscene/scene_generator.h"
#include "synthscene/text_resolver.h"

namespace carf::synth {
namespace {

SceneObject MakeObject(const std::string& id, ShapeKind shape, Colour colour, double x, double y,
                       double size = 0.05) {
  SceneObject o;
  o.id = id;
  o.shape.kind = shape;
  o.colour = colour;
  o.shape.base = Eigen::Vector3d(x, y, 0.75);
  o.shape.dims = shape == ShapeKind::kBox ? Eigen::Vector3d(size, size, size) : Eigen::Vector3d(size, 2 * size, 0);
  return o;
}

std::vector<testing::RefObject> RefObjects(const Scene& scene) {
  std::vector<testing::RefObject> out;
  for (const SceneObject& o : scene.objects) {
    out.push_back({o.id, ShapeName(o.shape.kind), ColourName(o.colour), PatternName(o.pattern), SizeName(o.size),
                   MaterialName(o.material), o.shape.base.x(), o.shape.base.y(), o.Height(), o.Volume()});
  }
  return out;
}

Expression Noun(Descriptor d) {
  Expression e;
  e.target = d;
  return e;
}

TEST(Expressions, AmbiguousDescriptorIsDetected) {
  Scene scene;
  scene.objects = {MakeObject("a", ShapeKind::kSphere, Colour::kRed, 0.0, 0.0),
                   MakeObject("b", ShapeKind::kSphere, Colour::kRed, 0.3, 0.0),
                   MakeObject("c", ShapeKind::kBox, Colour::kBlue, 0.1, 0.2)};
  Descriptor red_ball;
  red_ball.shape = ShapeKind::kSphere;
  red_ball.colour = Colour::kRed;
  const Resolution r = Resolve(scene, Noun(red_ball));
  EXPECT_EQ(r.objects.size(), 2u);
  EXPECT_FALSE(r.Unique());
  Descriptor box;
  box.shape = ShapeKind::kBox;
  EXPECT_TRUE(Resolve(scene, Noun(box)).Unique());
  // The two red balls are twins: no expression can name either of them, so
  // the generator refuses the scene instead of emitting an ambiguous one.
  Rng rng(1);
  EXPECT_TRUE(GenerateExpressions(scene, ExpressionOptions{}, rng).empty());
}

TEST(Expressions, RelationsSeparateTwins) {
  // Two red balls, each beside a different anchor.
  Scene scene;
  scene.objects = {MakeObject("ball_left", ShapeKind::kSphere, Colour::kRed, -0.3, 0.0),
                   MakeObject("ball_right", ShapeKind::kSphere, Colour::kRed, 0.3, 0.0),
                   MakeObject("cone", ShapeKind::kCone, Colour::kBlue, -0.3, 0.12),
                   MakeObject("torus", ShapeKind::kTorus, Colour::kGreen, 0.3, -0.12)};
  Expression e;
  e.target.shape = ShapeKind::kSphere;
  e.relation = Relation::kNextTo;
  Descriptor cone;
  cone.shape = ShapeKind::kCone;
  e.anchors = {cone};
  const Resolution r = Resolve(scene, e);
  ASSERT_TRUE(r.Unique());
  EXPECT_EQ(scene.objects[r.objects[0]].id, "ball_left");
  // A torus between the balls? It is off the segment: nothing.
  Expression between;
  between.target.shape = ShapeKind::kTorus;
  between.relation = Relation::kBetween;
  Descriptor any_ball;  // not unique: the anchors themselves must be unique
  any_ball.shape = ShapeKind::kSphere;
  between.anchors = {any_ball, cone};
  EXPECT_TRUE(Resolve(scene, between).objects.empty());
}

TEST(Expressions, SuperlativeNeedsAClearMargin) {
  Scene scene;
  scene.objects = {MakeObject("a", ShapeKind::kCylinder, Colour::kRed, 0.0, 0.0, 0.050),
                   MakeObject("b", ShapeKind::kCylinder, Colour::kBlue, 0.3, 0.0, 0.051)};
  Expression e;
  e.relation = Relation::kSuperlative;
  e.superlative = Superlative::kTallest;
  Resolution r = Resolve(scene, e);
  ASSERT_EQ(r.objects.size(), 1u);
  EXPECT_FALSE(r.clear);  // 2% taller is not "clearly the tallest"
  scene.objects[1].shape.dims.y() = 0.2;
  r = Resolve(scene, e);
  EXPECT_TRUE(r.Unique());
  EXPECT_EQ(scene.objects[r.objects[0]].id, "b");
}

// Generated expressions over many random scenes: each resolves to its
// target alone, both with the library's resolver and with the independent
// text resolver of the test, and all three levels occur.
TEST(Expressions, GeneratedExpressionsAreUnambiguous) {
  std::set<int> levels;
  std::set<std::string> relations;
  int scenes = 0, total = 0;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    SceneOptions options;
    options.num_objects = 5 + static_cast<int>(seed % 6);
    std::vector<Expression> exprs;
    Scene scene;
    for (int attempt = 0; attempt < 50 && exprs.empty(); ++attempt) {
      scene = GenerateScene(options, seed, attempt);
      Rng rng(seed * 31 + attempt);
      exprs = GenerateExpressions(scene, ExpressionOptions{}, rng);
    }
    if (exprs.empty()) continue;
    ++scenes;
    const auto refs = RefObjects(scene);
    std::set<std::string> described;
    for (const Expression& e : exprs) {
      ++total;
      levels.insert(e.level);
      relations.insert(RelationName(e.relation));
      const Resolution r = Resolve(scene, e);
      ASSERT_TRUE(r.Unique()) << e.text;
      EXPECT_EQ(scene.objects[r.objects[0]].id, e.object_id) << e.text;
      std::string error;
      const auto ids = testing::ResolveText(e.text, refs, &error);
      EXPECT_TRUE(error.empty()) << error;
      ASSERT_EQ(ids.size(), 1u) << "seed " << seed << ": '" << e.text << "'";
      EXPECT_EQ(ids[0], e.object_id) << e.text;
      described.insert(e.object_id);
    }
    EXPECT_EQ(described.size(), scene.objects.size()) << "every object has expressions";
  }
  EXPECT_GE(scenes, 35);
  EXPECT_EQ(levels, (std::set<int>{1, 2, 3}));
  EXPECT_TRUE(relations.count("next_to") && relations.count("between") && relations.count("superlative"));
  EXPECT_GT(total, 500);
}

TEST(SceneGenerator, DeterministicBySeed) {
  SceneOptions options;
  const Scene a = GenerateScene(options, 42), b = GenerateScene(options, 42), c = GenerateScene(options, 43);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    EXPECT_EQ(a.objects[i].shape.base, b.objects[i].shape.base);
    EXPECT_EQ(a.objects[i].shape.dims, b.objects[i].shape.dims);
    EXPECT_EQ(a.objects[i].colour, b.objects[i].colour);
  }
  EXPECT_NE(a.objects[0].shape.base, c.objects[0].shape.base);
  // No overlaps, everything on the table top.
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const auto& oi = a.objects[i].shape;
    EXPECT_LE(std::abs(oi.base.x()) + oi.FootprintRadius(), a.table.half_size.x());
    EXPECT_LE(std::abs(oi.base.y()) + oi.FootprintRadius(), a.table.half_size.y());
    for (size_t j = i + 1; j < a.objects.size(); ++j) {
      const auto& oj = a.objects[j].shape;
      EXPECT_GT((oi.base - oj.base).head<2>().norm(), oi.FootprintRadius() + oj.FootprintRadius());
    }
  }
}

TEST(Random, MersenneTwisterIsTheStandardOne) {
  // The C++ standard fixes the 10000th output of mt19937_64 for seed 5489.
  Rng rng(5489);
  uint64_t x = 0;
  for (int i = 0; i < 10000; ++i) x = rng.Bits();
  EXPECT_EQ(x, 9981545732273789042ull);
  Rng u(7);
  for (int i = 0; i < 1000; ++i) {
    const double v = u.Uniform();
    EXPECT_GE(v, 0.0);
    EXPECT_LT(v, 1.0);
    const int k = u.UniformInt(-2, 3);
    EXPECT_GE(k, -2);
    EXPECT_LE(k, 3);
  }
}

}  // namespace
}  // namespace carf::synth
