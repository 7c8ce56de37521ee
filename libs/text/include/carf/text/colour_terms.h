// Basic colour terms (Berlin and Kay's eleven: black, white, grey, red,
// orange, yellow, green, blue, purple, pink, brown) and the colour each names:
// what lets a referring expression's colour word be checked against what the
// Gaussians of an object look like (grounded_match.h).
//
// A colour is named from its hue, saturation and value (sRGB in [0, 1], as
// 3DGS stores its base colour): low saturation or value is achromatic (black,
// grey, white by value), otherwise the hue's bin (red below 15 degrees and
// from 340, orange to 45 — brown when dark —, yellow to 70, green to 170,
// blue to 260, purple to 310, pink to 340). Shading darkens a colour without
// turning its hue, so the bins are of hue, not of distance to a swatch.
#pragma once

#include <array>
#include <optional>
#include <string>

namespace carf::text {

inline constexpr std::array<const char*, 11> kColourTerms = {"black", "white", "grey",   "red",  "orange", "yellow",
                                                            "green", "blue",  "purple", "pink", "brown"};

// The basic term a colour word names ("gray" -> "grey", "violet" -> "purple"),
// none for a word that is not a colour term.
std::optional<std::string> ColourTermOfWord(const std::string& word);

// The basic term that names an sRGB colour (channels clamped to [0, 1]).
std::string ColourTermOf(float r, float g, float b);

}  // namespace carf::text
