#include "carf/synthscene/expressions.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "carf/core/error.h"

namespace carf::synth {

namespace {

// Margins of "clearly" (see the header and docs/synth.md).
constexpr double kNearestMargin = 1.25;     // runner-up at least 25% farther than the nearest
constexpr double kSuperlativeMargin = 1.15; // winner's key 15% beyond the runner-up
constexpr double kBetweenT[2] = {0.2, 0.8};
constexpr double kBetweenPerp = 0.3;
constexpr double kBetweenClearT[2] = {0.3, 0.7};
constexpr double kBetweenClearPerp = 0.2;
constexpr double kBetweenNearT[2] = {0.05, 0.95};
constexpr double kBetweenNearPerp = 0.45;

double PlaneDistance(const Scene& scene, int a, int b) {
  return (scene.objects[a].Footprint() - scene.objects[b].Footprint()).norm();
}

struct Neighbours {
  int nearest = -1;
  double d1 = INFINITY;  // distance to the nearest
  double d2 = INFINITY;  // distance to the runner-up
};

Neighbours NearestOthers(const Scene& scene, int i) {
  Neighbours n;
  for (int j = 0; j < static_cast<int>(scene.objects.size()); ++j) {
    if (j == i) continue;
    const double d = PlaneDistance(scene, i, j);
    if (d < n.d1) {
      n.d2 = n.d1;
      n.d1 = d;
      n.nearest = j;
    } else if (d < n.d2) {
      n.d2 = d;
    }
  }
  return n;
}

// Position of c relative to segment ab: parameter t along it and distance
// from the line, both relative to |ab|.
void SegmentCoordinates(const Scene& scene, int c, int a, int b, double* t, double* perp) {
  const Eigen::Vector2d pa = scene.objects[a].Footprint(), pb = scene.objects[b].Footprint();
  const Eigen::Vector2d pc = scene.objects[c].Footprint();
  const Eigen::Vector2d ab = pb - pa;
  const double len2 = ab.squaredNorm();
  *t = (pc - pa).dot(ab) / len2;
  const Eigen::Vector2d foot = pa + *t * ab;
  *perp = (pc - foot).norm() / std::sqrt(len2);
}

double SuperlativeKey(const SceneObject& obj, Superlative s) {
  return (s == Superlative::kTallest || s == Superlative::kShortest) ? obj.Height() : obj.Volume();
}

bool WantsMaximum(Superlative s) { return s == Superlative::kTallest || s == Superlative::kLargest; }

template <typename T>
const T& Pick(const std::vector<T>& v, Rng& rng) {
  return v[rng.UniformInt(0, static_cast<int>(v.size()) - 1)];
}

// Field masks of a descriptor built from an object's own attributes.
enum : int { kShapeBit = 1, kColourBit = 2, kPatternBit = 4, kSizeBit = 8, kMaterialBit = 16 };

std::optional<Descriptor> DescriptorOf(const SceneObject& obj, int mask) {
  Descriptor d;
  if (mask & kShapeBit) d.shape = obj.shape.kind;
  if (mask & kColourBit) d.colour = obj.colour;
  if (mask & kPatternBit) d.pattern = obj.pattern;
  if (mask & kSizeBit) {
    if (obj.size == SizeClass::kMedium) return std::nullopt;
    d.size = obj.size;
  }
  if (mask & kMaterialBit) d.material = obj.material;
  return d;
}

// Masks ordered from the shortest phrase to the longest; among equals,
// shape first, then colour, pattern, size, material (the order people use).
std::vector<int> MasksByLength() {
  std::vector<int> masks;
  for (int m = 1; m < 32; ++m) masks.push_back(m);
  std::stable_sort(masks.begin(), masks.end(), [](int a, int b) {
    const int pa = __builtin_popcount(a), pb = __builtin_popcount(b);
    if (pa != pb) return pa < pb;
    // Prefer masks with the shape (a noun) over the generic noun.
    if ((a & kShapeBit) != (b & kShapeBit)) return (a & kShapeBit) > (b & kShapeBit);
    return a < b;
  });
  return masks;
}

bool DescribesOnly(const Scene& scene, const Descriptor& d, int i) {
  const std::vector<int> m = MatchDescriptor(scene, d);
  return m.size() == 1 && m[0] == i;
}

// The shortest descriptor that names object i alone, if any.
std::optional<Descriptor> ShortestUniqueDescriptor(const Scene& scene, int i) {
  for (int mask : MasksByLength()) {
    const auto d = DescriptorOf(scene.objects[i], mask);
    if (d && DescribesOnly(scene, *d, i)) return d;
  }
  return std::nullopt;
}

std::string ExpressionText(const Expression& e, Rng& rng) {
  switch (e.relation) {
    case Relation::kNone: return "the " + DescriptorPhrase(e.target, rng);
    case Relation::kNextTo:
      return "the " + DescriptorPhrase(e.target, rng) + " next to the " + DescriptorPhrase(e.anchors[0], rng);
    case Relation::kBetween:
      return "the " + DescriptorPhrase(e.target, rng) + " between the " + DescriptorPhrase(e.anchors[0], rng) +
             " and the " + DescriptorPhrase(e.anchors[1], rng);
    case Relation::kSuperlative: {
      std::string text = std::string("the ") + SuperlativeName(e.superlative) + " " + DescriptorPhrase(e.target, rng);
      if (!e.target.shape && !e.target.colour && !e.target.pattern && !e.target.material && rng.Bernoulli(0.5)) {
        text += " on the table";
      }
      return text;
    }
  }
  return {};
}

// Keeps up to `limit` expressions with distinct texts, trying a few phrasings
// of each candidate in turn so that the kept ones differ in structure first.
void KeepPhrasings(std::vector<Expression> candidates, int limit, Rng& rng, std::set<std::string>* used,
                   std::vector<Expression>* out) {
  int kept = 0;
  for (int round = 0; round < 4 && kept < limit; ++round) {
    for (Expression& e : candidates) {
      if (kept >= limit) break;
      for (int attempt = 0; attempt < 4; ++attempt) {
        const std::string text = ExpressionText(e, rng);
        if (used->insert(text).second) {
          Expression copy = e;
          copy.text = text;
          out->push_back(copy);
          ++kept;
          break;
        }
      }
    }
  }
}

}  // namespace

bool Descriptor::Matches(const SceneObject& obj) const {
  if (shape && *shape != obj.shape.kind) return false;
  if (colour && *colour != obj.colour) return false;
  if (pattern && *pattern != obj.pattern) return false;
  if (size && *size != obj.size) return false;
  if (material && *material != obj.material) return false;
  return true;
}

int Descriptor::NumConstraints() const {
  return shape.has_value() + colour.has_value() + pattern.has_value() + size.has_value() + material.has_value();
}

const char* RelationName(Relation r) {
  switch (r) {
    case Relation::kNone: return "none";
    case Relation::kNextTo: return "next_to";
    case Relation::kBetween: return "between";
    case Relation::kSuperlative: return "superlative";
  }
  return "?";
}

const char* SuperlativeName(Superlative s) {
  static const char* kNames[] = {"tallest", "shortest", "largest", "smallest"};
  return kNames[static_cast<int>(s)];
}

std::vector<int> MatchDescriptor(const Scene& scene, const Descriptor& d) {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i) {
    if (d.Matches(scene.objects[i])) out.push_back(i);
  }
  return out;
}

Resolution Resolve(const Scene& scene, const Expression& expr) {
  Resolution r;
  const std::vector<int> candidates = MatchDescriptor(scene, expr.target);
  std::vector<int> anchors;
  for (const Descriptor& a : expr.anchors) {
    const std::vector<int> m = MatchDescriptor(scene, a);
    if (m.size() != 1) return Resolution{{}, false};
    anchors.push_back(m[0]);
  }
  auto is_anchor = [&](int c) { return std::find(anchors.begin(), anchors.end(), c) != anchors.end(); };
  switch (expr.relation) {
    case Relation::kNone:
      r.objects = candidates;
      break;
    case Relation::kNextTo: {
      if (anchors.size() != 1) return Resolution{{}, false};
      const int a = anchors[0];
      for (int c : candidates) {
        if (c == a) continue;
        const Neighbours n = NearestOthers(scene, c);
        if (n.nearest == a) {
          r.objects.push_back(c);
          if (n.d2 < kNearestMargin * n.d1) r.clear = false;
        } else if (PlaneDistance(scene, c, a) < kNearestMargin * n.d1) {
          r.clear = false;  // the anchor is almost as near as c's nearest
        }
      }
      break;
    }
    case Relation::kBetween: {
      if (anchors.size() != 2 || anchors[0] == anchors[1]) return Resolution{{}, false};
      for (int c : candidates) {
        if (is_anchor(c)) continue;
        double t = 0.0, perp = 0.0;
        SegmentCoordinates(scene, c, anchors[0], anchors[1], &t, &perp);
        if (t >= kBetweenT[0] && t <= kBetweenT[1] && perp <= kBetweenPerp) {
          r.objects.push_back(c);
          if (!(t >= kBetweenClearT[0] && t <= kBetweenClearT[1] && perp <= kBetweenClearPerp)) r.clear = false;
        } else if (t >= kBetweenNearT[0] && t <= kBetweenNearT[1] && perp <= kBetweenNearPerp) {
          r.clear = false;
        }
      }
      break;
    }
    case Relation::kSuperlative: {
      if (candidates.size() < 2) return Resolution{{}, false};
      std::vector<std::pair<double, int>> keyed;
      for (int c : candidates) {
        const double key = SuperlativeKey(scene.objects[c], expr.superlative);
        keyed.emplace_back(WantsMaximum(expr.superlative) ? -key : key, c);
      }
      std::sort(keyed.begin(), keyed.end());
      r.objects = {keyed[0].second};
      const double best = std::abs(keyed[0].first), second = std::abs(keyed[1].first);
      r.clear = WantsMaximum(expr.superlative) ? best >= kSuperlativeMargin * second
                                               : second >= kSuperlativeMargin * best;
      break;
    }
  }
  return r;
}

std::string DescriptorPhrase(const Descriptor& d, Rng& rng) {
  std::vector<std::string> words;
  if (d.size) words.push_back(*d.size == SizeClass::kSmall ? "small" : Pick<std::string>({"large", "big"}, rng));
  if (d.material) {
    words.push_back(*d.material == Material::kMatte ? "matte" : Pick<std::string>({"glossy", "shiny"}, rng));
  }
  if (d.colour) words.push_back(ColourName(*d.colour));
  std::string suffix;
  if (d.pattern) {
    const bool as_suffix = *d.pattern != Pattern::kPlain && rng.Bernoulli(0.35);
    if (as_suffix) {
      switch (*d.pattern) {
        case Pattern::kStriped: suffix = " with stripes"; break;
        case Pattern::kCheckered: suffix = " with a checkered pattern"; break;
        case Pattern::kDotted: suffix = Pick<std::string>({" with dots", " with polka dots"}, rng); break;
        case Pattern::kPlain: break;
      }
    } else {
      words.push_back(PatternName(*d.pattern));
    }
  }
  words.push_back(d.shape ? Pick(ShapeNouns(*d.shape), rng) : Pick<std::string>({"object", "thing"}, rng));
  std::string phrase;
  for (const std::string& w : words) phrase += (phrase.empty() ? "" : " ") + w;
  return phrase + suffix;
}

std::vector<Expression> GenerateExpressions(const Scene& scene, const ExpressionOptions& options, Rng& rng) {
  std::vector<Expression> out;
  std::set<std::string> used;
  const int n = static_cast<int>(scene.objects.size());
  const std::vector<int> masks = MasksByLength();
  for (int i = 0; i < n; ++i) {
    const SceneObject& obj = scene.objects[i];
    auto make = [&](int level, Relation rel, Descriptor target) {
      Expression e;
      e.level = level;
      e.relation = rel;
      e.target = target;
      e.object_id = obj.id;
      return e;
    };
    auto unique_for_i = [&](const Expression& e) {
      const Resolution r = Resolve(scene, e);
      return r.Unique() && r.objects[0] == i;
    };

    // Level 1: the noun alone.
    std::vector<Expression> level1;
    {
      Descriptor d;
      d.shape = obj.shape.kind;
      if (DescribesOnly(scene, d, i)) level1.push_back(make(1, Relation::kNone, d));
    }
    // Level 2: attribute sets that name the object alone: the shortest, the
    // most detailed, and one with the generic noun.
    std::vector<Expression> level2;
    {
      std::vector<Descriptor> unique;
      for (int mask : masks) {
        if ((mask & ~kShapeBit) == 0) continue;  // needs at least one attribute
        const auto d = DescriptorOf(obj, mask);
        if (d && DescribesOnly(scene, *d, i)) unique.push_back(*d);
      }
      if (!unique.empty()) {
        level2.push_back(make(2, Relation::kNone, unique.front()));
        Descriptor full;  // every attribute that is spoken, with the noun
        full = *DescriptorOf(obj, kShapeBit | kColourBit | kPatternBit | kMaterialBit);
        if (obj.size != SizeClass::kMedium) full.size = obj.size;
        if (rng.Bernoulli(0.5)) full.material.reset();
        if (DescribesOnly(scene, full, i)) level2.push_back(make(2, Relation::kNone, full));
        for (const Descriptor& d : unique) {
          if (!d.shape) {
            level2.push_back(make(2, Relation::kNone, d));
            break;
          }
        }
      }
    }
    // Level 3: relations.
    std::vector<Expression> level3;
    std::vector<Descriptor> targets;  // short target phrases for relations
    {
      Descriptor generic, noun, noun_colour;
      noun.shape = obj.shape.kind;
      noun_colour.shape = obj.shape.kind;
      noun_colour.colour = obj.colour;
      targets = {noun, generic, noun_colour};
    }
    const Neighbours nb = NearestOthers(scene, i);
    if (nb.nearest >= 0) {
      if (const auto anchor = ShortestUniqueDescriptor(scene, nb.nearest)) {
        for (const Descriptor& t : targets) {
          Expression e = make(3, Relation::kNextTo, t);
          e.anchors = {*anchor};
          if (unique_for_i(e)) {
            level3.push_back(e);
            break;
          }
        }
      }
    }
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        if (a == i || b == i) continue;
        const auto da = ShortestUniqueDescriptor(scene, a);
        const auto db = ShortestUniqueDescriptor(scene, b);
        if (!da || !db) continue;
        for (const Descriptor& t : targets) {
          Expression e = make(3, Relation::kBetween, t);
          e.anchors = rng.Bernoulli(0.5) ? std::vector<Descriptor>{*da, *db} : std::vector<Descriptor>{*db, *da};
          if (unique_for_i(e)) {
            level3.push_back(e);
            break;
          }
        }
      }
    }
    for (int s = 0; s < 4; ++s) {
      Descriptor generic, noun, colour;
      noun.shape = obj.shape.kind;
      colour.colour = obj.colour;
      for (const Descriptor& t : {generic, noun, colour}) {
        Expression e = make(3, Relation::kSuperlative, t);
        e.superlative = static_cast<Superlative>(s);
        if (unique_for_i(e)) {
          level3.push_back(e);
          break;
        }
      }
    }
    // Variety: shuffle the relation candidates before keeping a few.
    std::vector<Expression> shuffled;
    for (int k : rng.Permutation(static_cast<int>(level3.size()))) shuffled.push_back(level3[k]);

    const size_t before = out.size();
    KeepPhrasings(level1, options.max_per_level, rng, &used, &out);
    const size_t after1 = out.size();
    KeepPhrasings(level2, options.max_per_level, rng, &used, &out);
    const size_t after2 = out.size();
    KeepPhrasings(shuffled, options.max_per_level, rng, &used, &out);
    (void)after1;
    if (after2 == after1 || static_cast<int>(out.size() - before) < options.min_per_object) {
      // Not describable well enough: the caller draws another scene.
      return {};
    }
  }
  // Every kept expression must resolve to its own object alone.
  for (const Expression& e : out) {
    const Resolution r = Resolve(scene, e);
    CARF_ASSERT(r.Unique() && scene.objects[r.objects[0]].id == e.object_id);
  }
  return out;
}

}  // namespace carf::synth
