// Which known phrase an unseen one means: the references (a field's trained
// queries) are grouped (by their object), and a new phrase is matched to the
// group whose phrases it is closest to on average, then to that group's
// closest phrase. Closeness is BERTScore's F1 (Zhang et al., ICLR 2020):
// every word piece's state greedily matched by cosine to the other phrase's,
// weighted by the piece's inverse document frequency over the references
// (pieces every reference has, like "the", weigh nothing).
//
// Referring expressions name their target first and their landmarks after a
// spatial word ("the cup next to the plate"): pieces from the first of
// kRelationWords on weigh nothing, so "the plate" does not pull the match
// towards the plate (a phrase that starts with one keeps all its pieces).
// Why these choices, measured: docs/refer.md, "Unseen text".
#pragma once

#include <string>
#include <vector>

#include "carf/text/text_encoder.h"

namespace carf::text {

inline const std::vector<std::string> kRelationWords = {
    "between", "next", "near", "beside", "behind", "above", "below", "under", "beneath", "over", "on",
    "in", "of", "at", "by", "among", "around", "across", "against", "inside", "outside"};

// A phrase as the matcher reads it: its word pieces (no [CLS]/[SEP]), their
// states scaled to unit length, and each piece's head weight (1 before the
// first relation word, 0 after).
struct Phrase {
  std::vector<std::string> pieces;
  RowMatrixXf states;  // pieces x H, unit rows
  std::vector<float> head;
};
Phrase PhraseOf(const TextEmbedding& e);

class PhraseMatcher {
 public:
  PhraseMatcher() = default;
  // `groups[k]` is reference k's group; at least one reference.
  PhraseMatcher(std::vector<Phrase> references, std::vector<std::string> groups);

  size_t size() const { return references_.size(); }
  // BERTScore F1 of `a` against reference `k` (1 for the reference itself).
  double Similarity(const Phrase& a, size_t k) const;

  struct Match {
    size_t reference = 0;    // the closest phrase of the closest group
    std::string group;
    double group_score = 0;  // mean Similarity over the group's references
    double score = 0;        // Similarity to `reference`
  };
  Match Closest(const Phrase& a) const;
  // The same among the references of `allowed` groups only (all when empty).
  Match Closest(const Phrase& a, const std::vector<std::string>& allowed) const;

  const Phrase& reference(size_t k) const { return references_[k]; }
  // A piece's idf over the references (a piece no reference has: log(n + 1)).
  double Idf(const std::string& piece) const;

 private:
  // Piece weights: idf over the references x head, uniform when they sum to nothing.
  std::vector<double> Weights(const Phrase& p) const;
  // Similarity with `a`'s weights given (Closest computes them once).
  double Similarity(const Phrase& a, const std::vector<double>& wa, size_t k) const;

  std::vector<Phrase> references_;
  std::vector<std::string> groups_;
  std::vector<std::vector<double>> reference_weights_;
  std::vector<std::pair<std::string, double>> idf_;  // sorted by piece
};

}  // namespace carf::text
