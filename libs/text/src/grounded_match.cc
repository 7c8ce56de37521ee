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

GroundedMatcher::Match GroundedMatcher::Closest(const Phrase& a) const {
  const Reading r = Read(a);
  const std::vector<std::vector<double>> recall = PieceRecall(a);
  std::vector<size_t> cands(groups_.size());
  for (size_t g = 0; g < cands.size(); ++g) cands[g] = g;
  std::string reason;
  auto note = [&](const std::string& s) { reason += (reason.empty() ? "" : "; ") + s; };
  for (const std::string& c : r.colours) {
    cands = OfColour(cands, c);
    note("colour " + c);
  }
  if (!r.size.empty()) {
    std::vector<double> volumes;
    for (size_t g = 0; g < groups_.size(); ++g) {
      if (const ObjectTraits* t = TraitsOf(g)) volumes.push_back(t->volume);
    }
    if (!volumes.empty()) {
      std::nth_element(volumes.begin(), volumes.begin() + static_cast<std::ptrdiff_t>(volumes.size() / 2), volumes.end());
      const double median = volumes[volumes.size() / 2];
      std::vector<size_t> kept;
      for (size_t g : cands) {
        const ObjectTraits* t = TraitsOf(g);
        if (t && (r.size == "small" ? t->volume <= median : t->volume >= median)) kept.push_back(g);
      }
      if (!kept.empty()) cands = kept, note(r.size);
    }
  }
  auto content_score = [&](size_t g, const std::vector<size_t>& pieces) {
    double s = 0;
    for (size_t k : pieces) s += text_.Idf(a.pieces[k]) * recall[g][k];
    return s;
  };
  // The landmarks first: an object is not its own landmark.
  std::vector<size_t> anchors;
  std::string names;
  for (const Reading::Landmark& l : r.landmarks) {
    std::vector<size_t> pool(groups_.size());
    for (size_t g = 0; g < pool.size(); ++g) pool[g] = g;
    for (const std::string& c : l.colours) pool = OfColour(pool, c);
    // A landmark its words do not single out (a colour no object shows, no content) is no landmark.
    if (l.content.empty() && pool.size() == groups_.size()) continue;
    const size_t anchor = *std::max_element(pool.begin(), pool.end(), [&](size_t x, size_t y) {
      return content_score(x, l.content) < content_score(y, l.content);
    });
    if (!TraitsOf(anchor)) continue;
    anchors.push_back(anchor);
    names += (names.empty() ? "" : " and ") + groups_[anchor];
  }
  if (!anchors.empty()) {
    std::vector<size_t> kept;
    for (size_t g : cands) {
      if (std::find(anchors.begin(), anchors.end(), g) == anchors.end()) kept.push_back(g);
    }
    if (!kept.empty()) cands = kept;
  }
  auto best_of = [&](size_t k) {
    double best = -1;
    for (size_t g : cands) best = std::max(best, recall[g][k]);
    return best;
  };
  for (size_t k : r.noun) {  // the objects whose phrasings hold the noun nearly as well as the best
    const double best = best_of(k);
    std::vector<size_t> kept;
    for (size_t g : cands) {
      if (recall[g][k] >= best - kContentMargin) kept.push_back(g);
    }
    cands = kept;
  }
  std::vector<size_t> modifiers;
  for (size_t k : r.content) {
    if (std::find(r.noun.begin(), r.noun.end(), k) == r.noun.end()) modifiers.push_back(k);
  }
  if (!modifiers.empty() && cands.size() > 1) {  // then those holding the most of the other words (idf-weighted)
    std::vector<double> held(cands.size(), 0.0);
    for (size_t k : modifiers) {
      const double best = best_of(k);
      for (size_t c = 0; c < cands.size(); ++c) {
        if (recall[cands[c]][k] >= best - kContentMargin) held[c] += text_.Idf(a.pieces[k]);
      }
    }
    const double top = *std::max_element(held.begin(), held.end());
    std::vector<size_t> kept;
    for (size_t c = 0; c < cands.size(); ++c) {
      if (held[c] >= top) kept.push_back(cands[c]);
    }
    cands = kept;
  }
  size_t chosen = cands.front();
  std::vector<size_t> known;
  for (size_t g : cands) {
    if (TraitsOf(g)) known.push_back(g);
  }
  if (cands.size() > 1 && r.superlative.key != Key::kNone && !known.empty()) {
    auto key = [&](size_t g) {
      const ObjectTraits& t = *TraitsOf(g);
      return r.superlative.sign * (r.superlative.key == Key::kHeight ? t.height : t.volume);
    };
    chosen = *std::max_element(known.begin(), known.end(), [&](size_t x, size_t y) { return key(x) < key(y); });
    note(r.superlative.word + " of " + std::to_string(known.size()));
  } else if (cands.size() > 1 && !anchors.empty() && !known.empty()) {
    std::vector<size_t> targets;
    for (size_t g : known) {
      if (std::find(anchors.begin(), anchors.end(), g) == anchors.end()) targets.push_back(g);
    }
    if (!anchors.empty() && !targets.empty()) {
      auto distance = [&](size_t g) {
        const Eigen::Vector2d& x = TraitsOf(g)->footprint;
        if (anchors.size() >= 2) return SegmentDistance(x, TraitsOf(anchors[0])->footprint, TraitsOf(anchors[1])->footprint);
        return (x - TraitsOf(anchors[0])->footprint).norm();
      };
      chosen = *std::min_element(targets.begin(), targets.end(), [&](size_t x, size_t y) { return distance(x) < distance(y); });
      note(r.relation + " " + names + " (nearest of " + std::to_string(targets.size()) + ")");
    } else {
      chosen = *std::max_element(cands.begin(), cands.end(), [&](size_t x, size_t y) {
        return content_score(x, r.content) < content_score(y, r.content);
      });
    }
  } else if (cands.size() > 1) {
    double weight = 0;
    for (size_t k : r.content) weight += text_.Idf(a.pieces[k]);
    if (weight > 0) {
      chosen = *std::max_element(cands.begin(), cands.end(), [&](size_t x, size_t y) {
        return content_score(x, r.content) < content_score(y, r.content);
      });
    } else {
      std::vector<std::string> allowed;
      for (size_t g : cands) allowed.push_back(groups_[g]);
      const PhraseMatcher::Match m = text_.Closest(a, allowed);
      chosen = static_cast<size_t>(std::find(groups_.begin(), groups_.end(), m.group) - groups_.begin());
    }
  }
  Match m;
  static_cast<PhraseMatcher::Match&>(m) = text_.Closest(a, {groups_[chosen]});
  m.reason = reason.empty() ? "words" : reason;
  return m;
}

}  // namespace carf::text
