#include "carf/text/colour_terms.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace carf::text {

std::optional<std::string> ColourTermOfWord(const std::string& word) {
  static const std::map<std::string, std::string> kSynonyms = {
      {"gray", "grey"},    {"violet", "purple"}, {"magenta", "pink"}, {"golden", "yellow"},
      {"gold", "yellow"},  {"cyan", "blue"},     {"navy", "blue"},    {"crimson", "red"},
      {"scarlet", "red"},  {"lime", "green"},    {"silver", "grey"},  {"beige", "white"}};
  if (std::find_if(kColourTerms.begin(), kColourTerms.end(), [&](const char* t) { return word == t; }) !=
      kColourTerms.end()) {
    return word;
  }
  const auto it = kSynonyms.find(word);
  if (it != kSynonyms.end()) return it->second;
  return std::nullopt;
}

std::string ColourTermOf(float r, float g, float b) {
  r = std::clamp(r, 0.0f, 1.0f), g = std::clamp(g, 0.0f, 1.0f), b = std::clamp(b, 0.0f, 1.0f);
  const float v = std::max({r, g, b}), lo = std::min({r, g, b});
  const float s = v > 0 ? (v - lo) / v : 0.0f;
  // Achromatic: little saturation, or too dark for a hue to show.
  if (v < 0.12f || s < 0.25f) return v < 0.3f ? "black" : v < 0.65f ? "grey" : "white";
  const float d = v - lo;
  float h = v == r ? 60.0f * std::fmod((g - b) / d + 6.0f, 6.0f) : v == g ? 60.0f * ((b - r) / d + 2.0f)
                                                                          : 60.0f * ((r - g) / d + 4.0f);
  if (h < 15 || h >= 340) return "red";
  if (h < 45) return v < 0.35f ? "brown" : "orange";
  if (h < 70) return "yellow";
  if (h < 170) return "green";
  if (h < 260) return "blue";
  if (h < 310) return "purple";
  return "pink";
}

}  // namespace carf::text
