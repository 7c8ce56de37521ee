// Test-only: resolves the *text* of a referring expression against object
// attributes, independently of the library's structured resolver. It knows
// the vocabulary and the relation definitions of docs/synth.md, nothing of
// how the generator built the sentence.
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace carf::synth::testing {

struct RefObject {
  std::string id, shape, colour, pattern, size, material;
  double x = 0, y = 0, height = 0, volume = 0;
};

struct ParsedNoun {
  std::string shape, colour, pattern, size, material;  // empty = unconstrained
  bool ok = true;
  std::string error;
};

inline bool StartsWith(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }
inline bool EndsWith(const std::string& s, const std::string& p) {
  return s.size() >= p.size() && s.compare(s.size() - p.size(), p.size(), p) == 0;
}

inline ParsedNoun ParseNounPhrase(std::string phrase) {
  ParsedNoun n;
  if (StartsWith(phrase, "the ")) phrase = phrase.substr(4);
  const std::vector<std::pair<std::string, std::string>> suffixes = {
      {" with stripes", "striped"}, {" with a checkered pattern", "checkered"},
      {" with polka dots", "dotted"}, {" with dots", "dotted"}};
  for (const auto& [suffix, pattern] : suffixes) {
    if (EndsWith(phrase, suffix)) {
      phrase = phrase.substr(0, phrase.size() - suffix.size());
      n.pattern = pattern;
      break;
    }
  }
  static const std::map<std::string, std::pair<std::string, std::string>> kWords = {
      {"small", {"size", "small"}},       {"large", {"size", "large"}},       {"big", {"size", "large"}},
      {"matte", {"material", "matte"}},   {"glossy", {"material", "glossy"}}, {"shiny", {"material", "glossy"}},
      {"plain", {"pattern", "plain"}},    {"striped", {"pattern", "striped"}},
      {"checkered", {"pattern", "checkered"}}, {"dotted", {"pattern", "dotted"}},
      {"red", {"colour", "red"}},         {"orange", {"colour", "orange"}},   {"yellow", {"colour", "yellow"}},
      {"green", {"colour", "green"}},     {"blue", {"colour", "blue"}},       {"purple", {"colour", "purple"}},
      {"white", {"colour", "white"}},     {"black", {"colour", "black"}},
      {"sphere", {"shape", "sphere"}},    {"ball", {"shape", "sphere"}},      {"box", {"shape", "box"}},
      {"block", {"shape", "box"}},        {"cylinder", {"shape", "cylinder"}}, {"can", {"shape", "cylinder"}},
      {"cone", {"shape", "cone"}},        {"torus", {"shape", "torus"}},      {"ring", {"shape", "torus"}},
      {"donut", {"shape", "torus"}},      {"object", {"shape", ""}},          {"thing", {"shape", ""}}};
  std::istringstream words(phrase);
  std::string w;
  bool noun_seen = false;
  while (words >> w) {
    const auto it = kWords.find(w);
    if (it == kWords.end() || noun_seen) {
      n.ok = false;
      n.error = "unexpected word '" + w + "' in '" + phrase + "'";
      return n;
    }
    const auto& [field, value] = it->second;
    if (field == "shape") {
      n.shape = value;
      noun_seen = true;
    } else if (field == "size") n.size = value;
    else if (field == "material") n.material = value;
    else if (field == "pattern") n.pattern = value;
    else n.colour = value;
  }
  if (!noun_seen) {
    n.ok = false;
    n.error = "no noun in '" + phrase + "'";
  }
  return n;
}

inline bool NounMatches(const ParsedNoun& n, const RefObject& o) {
  return (n.shape.empty() || n.shape == o.shape) && (n.colour.empty() || n.colour == o.colour) &&
         (n.pattern.empty() || n.pattern == o.pattern) && (n.size.empty() || n.size == o.size) &&
         (n.material.empty() || n.material == o.material);
}

// Ids the text denotes; *error is set when the text does not parse.
inline std::vector<std::string> ResolveText(const std::string& text_in, const std::vector<RefObject>& objects,
                                            std::string* error) {
  std::string text = text_in;
  std::vector<std::string> out;
  auto matching = [&](const std::string& phrase, std::vector<int>* idx) {
    const ParsedNoun n = ParseNounPhrase(phrase);
    if (!n.ok) {
      *error = n.error;
      return false;
    }
    for (size_t i = 0; i < objects.size(); ++i) {
      if (NounMatches(n, objects[i])) idx->push_back(static_cast<int>(i));
    }
    return true;
  };
  auto dist = [&](int a, int b) { return std::hypot(objects[a].x - objects[b].x, objects[a].y - objects[b].y); };
  auto unique_anchor = [&](const std::string& phrase, int* a) {
    std::vector<int> m;
    if (!matching(phrase, &m)) return false;
    if (m.size() != 1) return false;
    *a = m[0];
    return true;
  };

  if (const size_t p = text.find(" next to "); p != std::string::npos) {
    std::vector<int> targets;
    int a = -1;
    if (!matching(text.substr(0, p), &targets) || !unique_anchor(text.substr(p + 9), &a)) return out;
    for (int c : targets) {
      if (c == a) continue;
      int nearest = -1;
      for (int j = 0; j < static_cast<int>(objects.size()); ++j) {
        if (j != c && (nearest < 0 || dist(c, j) < dist(c, nearest))) nearest = j;
      }
      if (nearest == a) out.push_back(objects[c].id);
    }
    return out;
  }
  if (const size_t p = text.find(" between "); p != std::string::npos) {
    const std::string rest = text.substr(p + 9);
    const size_t q = rest.find(" and ");
    if (q == std::string::npos) {
      *error = "between without and: " + text;
      return out;
    }
    std::vector<int> targets;
    int a = -1, b = -1;
    if (!matching(text.substr(0, p), &targets) || !unique_anchor(rest.substr(0, q), &a) ||
        !unique_anchor(rest.substr(q + 5), &b) || a == b) {
      return out;
    }
    for (int c : targets) {
      if (c == a || c == b) continue;
      const double abx = objects[b].x - objects[a].x, aby = objects[b].y - objects[a].y;
      const double len2 = abx * abx + aby * aby;
      const double t = ((objects[c].x - objects[a].x) * abx + (objects[c].y - objects[a].y) * aby) / len2;
      const double px = objects[a].x + t * abx - objects[c].x, py = objects[a].y + t * aby - objects[c].y;
      if (t >= 0.2 && t <= 0.8 && std::hypot(px, py) <= 0.3 * std::sqrt(len2)) out.push_back(objects[c].id);
    }
    return out;
  }
  if (StartsWith(text, "the ")) text = text.substr(4);
  for (const std::string sup : {"tallest", "shortest", "largest", "smallest"}) {
    if (!StartsWith(text, sup + " ")) continue;
    std::string phrase = text.substr(sup.size() + 1);
    if (EndsWith(phrase, " on the table")) phrase = phrase.substr(0, phrase.size() - 13);
    std::vector<int> m;
    if (!matching(phrase, &m) || m.size() < 2) return out;
    const bool by_height = sup == "tallest" || sup == "shortest";
    const bool maximum = sup == "tallest" || sup == "largest";
    int best = m[0];
    for (int c : m) {
      const double kc = by_height ? objects[c].height : objects[c].volume;
      const double kb = by_height ? objects[best].height : objects[best].volume;
      if (maximum ? kc > kb : kc < kb) best = c;
    }
    out.push_back(objects[best].id);
    return out;
  }
  std::vector<int> m;
  if (!matching(text, &m)) return out;
  for (int c : m) out.push_back(objects[c].id);
  return out;
}

}  // namespace carf::synth::testing
