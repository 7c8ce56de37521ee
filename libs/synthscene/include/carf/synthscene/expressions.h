// Referring expressions over a synthetic scene: a small grammar, a resolver
// that says which objects an expression denotes, and a generator that keeps
// only expressions that denote exactly one object, clearly.
//
// Three levels (the target object is always recorded):
//   1  noun only                "the cone", "the ring"
//   2  attributes + noun        "the small red striped box", "the glossy object"
//   3  relations that do not depend on the viewpoint
//        next to               "the ball next to the blue cylinder"
//        between               "the box between the cone and the torus"
//        superlative            "the tallest object on the table", "the smallest red object"
//
// Relations are defined on the table plane (footprint centres), so they hold
// from every camera:
//   next_to(A, B)     B is A's nearest other object.
//   between(A, B, C)  A's centre projects onto segment BC at t in [0.2, 0.8]
//                     and lies within 0.3 |BC| of it.
//   tallest/shortest  by top height; largest/smallest by volume; only among
//                     at least two objects that match the descriptor.
// "Clearly" adds margins so that no other object is close to satisfying the
// relation (docs/synth.md lists them); generated expressions are clear.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "carf/synthscene/random.h"
#include "carf/synthscene/scene.h"

namespace carf::synth {

// A noun phrase without relations: unset fields match anything; an unset
// shape is the generic noun ("object", "thing"). SizeClass::kMedium is never
// spoken, so descriptors never constrain it.
struct Descriptor {
  std::optional<ShapeKind> shape;
  std::optional<Colour> colour;
  std::optional<Pattern> pattern;
  std::optional<SizeClass> size;
  std::optional<Material> material;

  bool Matches(const SceneObject& obj) const;
  int NumConstraints() const;
};

enum class Relation { kNone, kNextTo, kBetween, kSuperlative };
enum class Superlative { kTallest, kShortest, kLargest, kSmallest };

const char* RelationName(Relation r);        // "none", "next_to", "between", "superlative"
const char* SuperlativeName(Superlative s);  // "tallest", ...

struct Expression {
  Descriptor target;
  Relation relation = Relation::kNone;
  std::vector<Descriptor> anchors;  // 1 for next_to, 2 for between
  Superlative superlative = Superlative::kTallest;
  int level = 1;
  std::string text;       // the sentence
  std::string object_id;  // the target object's id
};

struct Resolution {
  std::vector<int> objects;  // indices into scene.objects denoted by the expression
  bool clear = true;         // no other object is within the margins of the relation
  bool Unique() const { return objects.size() == 1 && clear; }
};

// Objects matching a descriptor (indices, ascending).
std::vector<int> MatchDescriptor(const Scene& scene, const Descriptor& d);

// What the structured expression denotes (text is ignored). Anchors that do
// not denote exactly one object make the expression denote nothing.
Resolution Resolve(const Scene& scene, const Expression& expr);

// Renders a descriptor as a noun phrase without article, drawing synonyms
// and word-order variants from rng ("small red striped box", "box with stripes").
std::string DescriptorPhrase(const Descriptor& d, Rng& rng);

struct ExpressionOptions {
  int max_per_level = 2;   // phrasings kept per object and level
  int min_per_object = 3;  // a scene whose objects have fewer is rejected
};

// Unambiguous expressions for every object, ordered by object then level.
std::vector<Expression> GenerateExpressions(const Scene& scene, const ExpressionOptions& options, Rng& rng);

}  // namespace carf::synth
