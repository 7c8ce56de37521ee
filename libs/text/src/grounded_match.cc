#include "carf/text/grounded_match.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "carf/core/error.h"
#include "carf/text/colour_terms.h"

namespace carf::text {

namespace {

enum class Key { kNone, kHeight, kVolume };
struct Superlative {
  Key key = Key::kNone;
  double sign = 1;  // +1: the largest key wins
  std::string word;
};

Superlative SuperlativeOf(const std::string& word) {
  static const std::map<std::string, std::pair<Key, double>> kWords = {
      {"tallest", {Key::kHeight, 1}},   {"highest", {Key::kHeight, 1}},  {"shortest", {Key::kHeight, -1}},
      {"lowest", {Key::kHeight, -1}},   {"largest", {Key::kVolume, 1}},  {"biggest", {Key::kVolume, 1}},
      {"smallest", {Key::kVolume, -1}}, {"tiniest", {Key::kVolume, -1}}, {"littlest", {Key::kVolume, -1}}};
  const auto it = kWords.find(word);
  if (it == kWords.end()) return {};
  return {it->second.first, it->second.second, word};
}

// "small" / "large" for a size adjective, "" otherwise.
std::string SizeOf(const std::string& word) {
  if (word == "small" || word == "little" || word == "tiny") return "small";
  if (word == "big" || word == "large" || word == "huge") return "large";
  return "";
}

bool IsGeneric(const std::string& word) {
  static const std::vector<std::string> kGeneric = {"thing", "things", "object", "objects", "one",
                                                    "item",  "items",  "the",    "a",       "an"};
  return std::find(kGeneric.begin(), kGeneric.end(), word) != kGeneric.end();
}

// Words that name the same thing (whole words). The text model's states do
// not know them: "donut" and "ring" are as far apart as "donut" and "cone"
// (docs/refer.md, "Unseen text").
bool Synonyms(const std::string& a, const std::string& b) {
  static const std::vector<std::vector<std::string>> kSets = {
      {"sphere", "ball", "globe", "orb"},          {"box", "block", "cube", "brick"},
      {"cylinder", "can", "tube", "tin"},          {"torus", "ring", "donut", "doughnut", "hoop"},
      {"shiny", "glossy"},                         {"striped", "stripes", "stripy"},
      {"dotted", "dots", "dot", "spotted"},        {"checkered", "chequered", "checked"}};
  if (a == b) return true;
  for (const auto& set : kSets) {
    if (std::find(set.begin(), set.end(), a) != set.end() && std::find(set.begin(), set.end(), b) != set.end()) {
      return true;
    }
  }
  return false;
}

bool IsProximity(const std::string& word) {
  return word == "next" || word == "near" || word == "beside" || word == "by";
}

// Each piece's whole word (word pieces "##..." joined to the word they continue).
std::vector<std::string> WordsOf(const std::vector<std::string>& pieces) {
  std::vector<std::string> words(pieces.size());
  size_t start = 0;
  for (size_t k = 0; k <= pieces.size(); ++k) {
    if (k == pieces.size() || k == 0 || pieces[k].rfind("##", 0) != 0) {
      if (k > start) {
        std::string w;
        for (size_t j = start; j < k; ++j) w += pieces[j].rfind("##", 0) == 0 ? pieces[j].substr(2) : pieces[j];
        for (size_t j = start; j < k; ++j) words[j] = w;
      }
      start = k;
    }
  }
  return words;
}

double SegmentDistance(const Eigen::Vector2d& x, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((x - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (x - (a + t * ab)).norm();
}

}  // namespace

struct GroundedMatcher::Reading {
  std::vector<std::string> words;
  Superlative superlative;
  std::string size;
  std::vector<std::string> colours;   // the head's colour terms
  std::vector<size_t> content;        // the head's content pieces
  std::vector<size_t> noun;           // those of its noun (the last word before "with" or the head's end)
  std::string relation;               // the relation word whose landmarks are read ("" if none)
  struct Landmark {
    std::vector<std::string> colours;
    std::vector<size_t> content;
  };
  std::vector<Landmark> landmarks;
};

GroundedMatcher::GroundedMatcher(std::vector<Phrase> references, std::vector<std::string> references_groups,
                                 std::vector<std::string> groups, std::vector<ObjectTraits> traits)
    : text_(std::move(references), references_groups), groups_(std::move(groups)), traits_(std::move(traits)) {
  for (const std::string& g : references_groups) {
    if (std::find(groups_.begin(), groups_.end(), g) == groups_.end()) groups_.push_back(g);
  }
  CARF_ASSERT(traits_.empty() || traits_.size() == groups_.size());
  refs_.resize(groups_.size());
  for (size_t k = 0; k < references_groups.size(); ++k) {
    refs_[static_cast<size_t>(std::find(groups_.begin(), groups_.end(), references_groups[k]) - groups_.begin())]
        .push_back(k);
  }
}

const ObjectTraits* GroundedMatcher::TraitsOf(size_t group) const {
  return traits_.empty() || !traits_[group].known ? nullptr : &traits_[group];
}

GroundedMatcher::Reading GroundedMatcher::Read(const Phrase& a) const {
  Reading r;
  r.words = WordsOf(a.pieces);
  const bool traits = !traits_.empty();
  size_t relation = a.pieces.size();
  for (size_t k = 0; k < a.head.size(); ++k) {
    if (a.head[k] == 0) {
      relation = k;
      break;
    }
  }
  for (size_t k = 0; k < relation; ++k) {
    const std::string& w = r.words[k];
    if (IsGeneric(w)) continue;
    if (const Superlative s = SuperlativeOf(w); s.key != Key::kNone) {
      r.superlative = s;
      continue;
    }
    if (traits) {
      if (const std::string s = SizeOf(w); !s.empty()) {
        r.size = s;
        continue;
      }
      if (const auto c = ColourTermOfWord(w)) {
        if (std::find(r.colours.begin(), r.colours.end(), *c) == r.colours.end()) r.colours.push_back(*c);
        continue;
      }
    }
    if (text_.Idf(a.pieces[k]) > 0) r.content.push_back(k);
  }
  size_t end = relation;  // the noun phrase ends at "with" ("the thing with a checkered pattern")
  for (size_t k = 0; k < relation; ++k) {
    if (r.words[k] == "with") {
      end = k;
      break;
    }
  }
  if (end > 0) {
    for (size_t k : r.content) {
      if (k < end && r.words[k] == r.words[end - 1]) r.noun.push_back(k);
    }
  }
  if (relation < a.pieces.size() && (r.words[relation] == "between" || IsProximity(r.words[relation]))) {
    r.relation = r.words[relation];
    r.landmarks.emplace_back();
    for (size_t k = relation + 1; k < a.pieces.size(); ++k) {
      const std::string& w = r.words[k];
      if (r.relation == "between" && w == "and" && r.landmarks.size() == 1) {
        r.landmarks.emplace_back();
        continue;
      }
      if (IsGeneric(w) || w == "to") continue;
      if (const auto c = ColourTermOfWord(w); c && traits) {
        r.landmarks.back().colours.push_back(*c);
      } else if (text_.Idf(a.pieces[k]) > 0) {
        r.landmarks.back().content.push_back(k);
      }
    }
    r.landmarks.erase(std::remove_if(r.landmarks.begin(), r.landmarks.end(),
                                     [](const Reading::Landmark& l) { return l.colours.empty() && l.content.empty(); }),
                      r.landmarks.end());
  }
  return r;
}

std::vector<std::vector<double>> GroundedMatcher::PieceRecall(const Phrase& a) const {
  std::vector<std::vector<double>> recall(groups_.size(), std::vector<double>(a.pieces.size(), -1.0));
  const std::vector<std::string> wa = WordsOf(a.pieces);
  for (size_t g = 0; g < groups_.size(); ++g) {
    for (size_t k : refs_[g]) {
      const Phrase& b = text_.reference(k);
      const std::vector<std::string> wb = WordsOf(b.pieces);
      const Eigen::MatrixXf cos = a.states * b.states.transpose();
      for (Eigen::Index i = 0; i < cos.rows(); ++i) {
        for (Eigen::Index j = 0; j < cos.cols(); ++j) {
          const auto bi = static_cast<size_t>(j);
          if (b.head[bi] == 0) continue;  // an object's words are its phrasings' heads
          const double c = Synonyms(wa[static_cast<size_t>(i)], wb[bi]) ? 1.0 : static_cast<double>(cos(i, j));
          double& best = recall[g][static_cast<size_t>(i)];
          best = std::max(best, c);
        }
      }
    }
  }
  return recall;
}

std::vector<size_t> GroundedMatcher::OfColour(const std::vector<size_t>& cands, const std::string& term) const {
  std::vector<size_t> named, most;
  double top = 0;
  for (size_t g : cands) {
    const ObjectTraits* t = TraitsOf(g);
    if (!t || t->colours.empty()) continue;
    if (t->colours.front().first == term) named.push_back(g);
    for (const auto& [name, share] : t->colours) {
      if (name != term) continue;
      if (share > top) top = share, most.clear();
      if (share >= top) most.push_back(g);
    }
  }
  if (!named.empty()) return named;
  if (!most.empty()) return most;
  return cands;
}

// One text being resolved: its reading, its pieces' recall per object, the
// candidates left and what decided so far.
struct GroundedMatcher::Context {
  const Phrase& a;
  Reading r;
  std::vector<std::vector<double>> recall;  // [group][piece]
  std::vector<size_t> cands;
  std::vector<size_t> anchors;  // the landmarks' objects
  std::string anchor_names, reason;

  void Note(const std::string& s) { reason += (reason.empty() ? "" : "; ") + s; }
  void Keep(const std::vector<size_t>& kept) {
    if (!kept.empty()) cands = kept;
  }
  double BestOf(size_t k) const {
    double best = -1;
    for (size_t g : cands) best = std::max(best, recall[g][k]);
    return best;
  }
};

double GroundedMatcher::WordScore(const Context& c, size_t group, const std::vector<size_t>& pieces) const {
  double s = 0;
  for (size_t k : pieces) s += text_.Idf(c.a.pieces[k]) * c.recall[group][k];
  return s;
}

void GroundedMatcher::NarrowByTraits(Context& c) const {
  for (const std::string& colour : c.r.colours) {
    c.cands = OfColour(c.cands, colour);
    c.Note("colour " + colour);
  }
  if (c.r.size.empty()) return;
  std::vector<double> volumes;
  for (size_t g = 0; g < groups_.size(); ++g) {
    if (const ObjectTraits* t = TraitsOf(g)) volumes.push_back(t->volume);
  }
  if (volumes.empty()) return;
  std::nth_element(volumes.begin(), volumes.begin() + static_cast<std::ptrdiff_t>(volumes.size() / 2), volumes.end());
  const double median = volumes[volumes.size() / 2];
  std::vector<size_t> kept;
  for (size_t g : c.cands) {
    const ObjectTraits* t = TraitsOf(g);
    if (t && (c.r.size == "small" ? t->volume <= median : t->volume >= median)) kept.push_back(g);
  }
  if (!kept.empty()) c.Note(c.r.size);
  c.Keep(kept);
}

void GroundedMatcher::FindAnchors(Context& c) const {
  for (const Reading::Landmark& l : c.r.landmarks) {
    std::vector<size_t> pool(groups_.size());
    for (size_t g = 0; g < pool.size(); ++g) pool[g] = g;
    for (const std::string& colour : l.colours) pool = OfColour(pool, colour);
    // A landmark its words do not single out (a colour no object shows, no content) is no landmark.
    if (l.content.empty() && pool.size() == groups_.size()) continue;
    const size_t anchor = *std::max_element(pool.begin(), pool.end(), [&](size_t x, size_t y) {
      return WordScore(c, x, l.content) < WordScore(c, y, l.content);
    });
    if (!TraitsOf(anchor)) continue;
    c.anchors.push_back(anchor);
    c.anchor_names += (c.anchor_names.empty() ? "" : " and ") + groups_[anchor];
  }
  std::vector<size_t> kept;  // an object is not its own landmark
  for (size_t g : c.cands) {
    if (std::find(c.anchors.begin(), c.anchors.end(), g) == c.anchors.end()) kept.push_back(g);
  }
  c.Keep(kept);
}

void GroundedMatcher::NarrowByWords(Context& c) const {
  for (size_t k : c.r.noun) {  // the objects whose phrasings hold the noun nearly as well as the best
    const double best = c.BestOf(k);
    std::vector<size_t> kept;
    for (size_t g : c.cands) {
      if (c.recall[g][k] >= best - kContentMargin) kept.push_back(g);
    }
    c.cands = kept;
  }
  std::vector<size_t> modifiers;
  for (size_t k : c.r.content) {
    if (std::find(c.r.noun.begin(), c.r.noun.end(), k) == c.r.noun.end()) modifiers.push_back(k);
  }
  if (modifiers.empty() || c.cands.size() < 2) return;
  // Then those holding the most of the other words (idf-weighted).
  std::vector<double> held(c.cands.size(), 0.0);
  for (size_t k : modifiers) {
    const double best = c.BestOf(k);
    for (size_t i = 0; i < c.cands.size(); ++i) {
      if (c.recall[c.cands[i]][k] >= best - kContentMargin) held[i] += text_.Idf(c.a.pieces[k]);
    }
  }
  const double top = *std::max_element(held.begin(), held.end());
  std::vector<size_t> kept;
  for (size_t i = 0; i < c.cands.size(); ++i) {
    if (held[i] >= top) kept.push_back(c.cands[i]);
  }
  c.cands = kept;
}

size_t GroundedMatcher::Decide(Context& c) const {
  if (c.cands.size() == 1) return c.cands.front();
  std::vector<size_t> known;
  for (size_t g : c.cands) {
    if (TraitsOf(g)) known.push_back(g);
  }
  if (c.r.superlative.key != Key::kNone && !known.empty()) {
    auto key = [&](size_t g) {
      const ObjectTraits& t = *TraitsOf(g);
      return c.r.superlative.sign * (c.r.superlative.key == Key::kHeight ? t.height : t.volume);
    };
    c.Note(c.r.superlative.word + " of " + std::to_string(known.size()));
    return *std::max_element(known.begin(), known.end(), [&](size_t x, size_t y) { return key(x) < key(y); });
  }
  std::vector<size_t> targets;  // the anchors are out of the candidates unless nothing else was left
  for (size_t g : known) {
    if (std::find(c.anchors.begin(), c.anchors.end(), g) == c.anchors.end()) targets.push_back(g);
  }
  if (!c.anchors.empty() && !targets.empty()) {
    auto distance = [&](size_t g) {
      const Eigen::Vector2d& x = TraitsOf(g)->footprint;
      if (c.anchors.size() >= 2) {
        return SegmentDistance(x, TraitsOf(c.anchors[0])->footprint, TraitsOf(c.anchors[1])->footprint);
      }
      return (x - TraitsOf(c.anchors[0])->footprint).norm();
    };
    c.Note(c.r.relation + " " + c.anchor_names + " (nearest of " + std::to_string(targets.size()) + ")");
    return *std::min_element(targets.begin(), targets.end(), [&](size_t x, size_t y) { return distance(x) < distance(y); });
  }
  double weight = 0;
  for (size_t k : c.r.content) weight += text_.Idf(c.a.pieces[k]);
  if (weight > 0) {
    return *std::max_element(c.cands.begin(), c.cands.end(), [&](size_t x, size_t y) {
      return WordScore(c, x, c.r.content) < WordScore(c, y, c.r.content);
    });
  }
  std::vector<std::string> allowed;
  for (size_t g : c.cands) allowed.push_back(groups_[g]);
  const PhraseMatcher::Match m = text_.Closest(c.a, allowed);
  return static_cast<size_t>(std::find(groups_.begin(), groups_.end(), m.group) - groups_.begin());
}

GroundedMatcher::Match GroundedMatcher::Closest(const Phrase& a) const {
  Context c{a, Read(a), PieceRecall(a), {}, {}, {}, {}};
  for (size_t g = 0; g < groups_.size(); ++g) c.cands.push_back(g);
  NarrowByTraits(c);
  FindAnchors(c);
  NarrowByWords(c);
  const size_t chosen = Decide(c);
  Match m;
  static_cast<PhraseMatcher::Match&>(m) = text_.Closest(a, {groups_[chosen]});
  m.reason = c.reason.empty() ? "words" : c.reason;
  return m;
}

}  // namespace carf::text
