// Which trained object an unseen referring expression means, with the scene's
// help: the words are read against the trained phrasings (phrase_match.h) and,
// where they say what the words of other objects' phrasings cannot, against
// what each object is — its colour, its height and size, where it stands.
//
//   "the shortest red thing"       red objects (by their Gaussians' colour), then the lowest
//   "the cone next to the plain can"   the cones (by the phrasings), then the one nearest the can
//   "the cylinder between A and B"     the cylinders, then the one nearest the segment A–B
//
// Read as (docs/refer.md, "Unseen text"): the head (the words before the first
// relation word) and its landmarks after it. In the head, a superlative
// (tallest/highest, shortest/lowest: height; largest/biggest,
// smallest/tiniest: size), a size adjective (small/little/tiny: at most the
// median size of the scene's objects; big/large/huge: at least it), colour
// terms (colour_terms.h) and generic nouns (thing, object, one, item: they
// say nothing) are taken apart; the other pieces are the content.
// Candidates: every object; then, with traits, those of the named colour (or,
// if none is, those showing most of it) and of the named size; then, for each
// content piece, the objects whose phrasings hold it nearly as well as the
// best does (greedy cosine within kContentMargin of the best). Among several
// left: the superlative decides by the traits; else the relation (between,
// next/near/beside/by) by the distance to its landmarks, each landmark an
// object resolved the same way (its colour and content pieces); else the
// content's idf-weighted recall over the object's phrasings, or, without
// content, the phrase matcher's mean F1. The answering phrasing is the
// closest one (F1) of the chosen object. Without traits (none given, or an
// object whose selection is empty) the rules that need them are skipped.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "carf/text/phrase_match.h"

namespace carf::text {

// What an object is, as far as referring expressions go (measured from its
// Gaussians: refer/object_traits.h).
struct ObjectTraits {
  bool known = false;          // false: nothing measured (no Gaussians)
  Eigen::Vector2d footprint{0, 0};  // where it stands, in the ground plane
  double height = 0;           // extent along the scene's up
  double volume = 0;           // size
  std::vector<std::pair<std::string, double>> colours;  // basic term -> share of its weight, largest first
};

// The greedy-cosine margin of "holds a piece nearly as well as the best"
// (measured over 725 phrasings of 24 carf_synth scenes: docs/refer.md).
inline constexpr double kContentMargin = 0.2;

class GroundedMatcher {
 public:
  // `traits[k]` is group k's in `groups` order (empty: no traits at all).
  GroundedMatcher(std::vector<Phrase> references, std::vector<std::string> references_groups,
                  std::vector<std::string> groups = {}, std::vector<ObjectTraits> traits = {});

  struct Match : PhraseMatcher::Match {
    std::string reason;  // what decided, for the log line ("colour red; tallest of 2")
  };
  Match Closest(const Phrase& a) const;
  const PhraseMatcher& text() const { return text_; }

 private:
  struct Reading;
  struct Context;
  Reading Read(const Phrase& a) const;
  // The steps of Closest, in order: colour and size; the landmarks' objects
  // (and the candidates without them); the noun, then the other words; the
  // superlative, the relation or the words among those left.
  void NarrowByTraits(Context& c) const;
  void FindAnchors(Context& c) const;
  void NarrowByWords(Context& c) const;
  size_t Decide(Context& c) const;
  // The idf-weighted recall of `pieces` by `group`'s phrasings.
  double WordScore(const Context& c, size_t group, const std::vector<size_t>& pieces) const;
  // Per group, per piece of `a`: the best cosine of the piece with the group's head pieces.
  std::vector<std::vector<double>> PieceRecall(const Phrase& a) const;
  const ObjectTraits* TraitsOf(size_t group) const;
  // Objects of `cands` of the colour `term` (those showing most of it if none is).
  std::vector<size_t> OfColour(const std::vector<size_t>& cands, const std::string& term) const;

  PhraseMatcher text_;
  std::vector<std::string> groups_;        // distinct, in order
  std::vector<std::vector<size_t>> refs_;  // per group, its references
  std::vector<ObjectTraits> traits_;
};

}  // namespace carf::text
