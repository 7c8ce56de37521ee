// The grounded matcher (text/grounded_match.h) and the colour terms
// (text/colour_terms.h): each rule decides where the words alone cannot —
// the superlative by the traits, the relation by the landmarks' places, the
// colour by what the object looks like, the size by the scene's median;
// synonyms, the noun before the other words, a landmark not its own target;
// without traits the words alone answer.
#include <gtest/gtest.h>

#include "carf/text/colour_terms.h"
#include "carf/text/grounded_match.h"
#include "phrase_words.h"

namespace carf::text {
namespace {

using testing::Words;

TEST(ColourTermsTest, HueNamesTheColourWhateverTheShading) {
  EXPECT_EQ(ColourTermOf(0.9f, 0.1f, 0.1f), "red");
  EXPECT_EQ(ColourTermOf(0.45f, 0.05f, 0.05f), "red");  // the same red in shadow
  EXPECT_EQ(ColourTermOf(0.85f, 0.30f, 0.03f), "orange");
  EXPECT_EQ(ColourTermOf(0.30f, 0.12f, 0.03f), "brown");
  EXPECT_EQ(ColourTermOf(0.85f, 0.72f, 0.05f), "yellow");
  EXPECT_EQ(ColourTermOf(0.08f, 0.50f, 0.10f), "green");
  EXPECT_EQ(ColourTermOf(0.05f, 0.15f, 0.75f), "blue");
  EXPECT_EQ(ColourTermOf(0.38f, 0.08f, 0.55f), "purple");
  EXPECT_EQ(ColourTermOf(0.95f, 0.40f, 0.70f), "pink");
  EXPECT_EQ(ColourTermOf(0.85f, 0.85f, 0.82f), "white");
  EXPECT_EQ(ColourTermOf(0.50f, 0.50f, 0.52f), "grey");
  EXPECT_EQ(ColourTermOf(0.03f, 0.03f, 0.04f), "black");
  EXPECT_EQ(ColourTermOf(1.7f, -0.2f, -0.1f), "red");  // clamped
  EXPECT_EQ(ColourTermOfWord("gray"), "grey");
  EXPECT_EQ(ColourTermOfWord("violet"), "purple");
  EXPECT_EQ(ColourTermOfWord("blue"), "blue");
  EXPECT_FALSE(ColourTermOfWord("cone").has_value());
  for (const char* term : kColourTerms) EXPECT_EQ(ColourTermOfWord(term), term);
}

ObjectTraits Traits(double x, double y, double height, double volume, const std::string& colour) {
  ObjectTraits t;
  t.known = true;
  t.footprint = {x, y};
  t.height = height;
  t.volume = volume;
  t.colours = {{colour, 0.8}, {"black", 0.2}};
  return t;
}

// Three cones and a ball; no phrasing names a colour, a height or a place.
class GroundedMatchTest : public ::testing::Test {
 protected:
  GroundedMatchTest() : w_(64) {
    refs_ = {w_.Of({"the", "striped", "cone"}), w_.Of({"the", "plain", "cone"}), w_.Of({"the", "dotted", "cone"}),
             w_.Of({"the", "ball"}),            w_.Of({"the", "matte", "ball"})};
    groups_ = {"a", "b", "c", "d", "d"};
    //                   footprint  height volume colour
    traits_ = {Traits(0, 0, 1.0, 1.0, "red"), Traits(1, 0, 2.0, 6.0, "blue"), Traits(4, 0, 1.5, 2.0, "red"),
               Traits(2, 0, 3.0, 5.0, "green")};
  }
  GroundedMatcher Matcher(bool traits = true) const {
    return GroundedMatcher(refs_, groups_, {"a", "b", "c", "d"}, traits ? traits_ : std::vector<ObjectTraits>{});
  }
  std::string Group(const std::vector<std::string>& words, bool traits = true) {
    return Matcher(traits).Closest(w_.Of(words)).group;
  }
  Words w_;
  std::vector<Phrase> refs_;
  std::vector<std::string> groups_;
  std::vector<ObjectTraits> traits_;
};

TEST_F(GroundedMatchTest, TheSuperlativeDecidesAmongTheObjectsTheWordsName) {
  EXPECT_EQ(Group({"the", "tallest", "cone"}), "b");   // the ball is taller, but not a cone
  EXPECT_EQ(Group({"the", "tallest", "thing"}), "d");  // a generic noun names every object
  EXPECT_EQ(Group({"the", "shortest", "cone"}), "a");
  EXPECT_EQ(Group({"the", "smallest", "object"}), "a");
  EXPECT_EQ(Group({"the", "largest", "cone"}), "b");
  const GroundedMatcher::Match m = Matcher().Closest(w_.Of({"the", "tallest", "cone"}));
  EXPECT_EQ(m.reason, "tallest of 3");
  EXPECT_EQ(groups_[m.reference], "b");
}

TEST_F(GroundedMatchTest, ColourAndSizeComeFromTheTraits) {
  EXPECT_EQ(Group({"the", "blue", "cone"}), "b");
  EXPECT_EQ(Group({"the", "green", "thing"}), "d");
  EXPECT_EQ(Group({"the", "tallest", "red", "cone"}), "c");  // red: a and c; c is taller
  EXPECT_EQ(Group({"the", "big", "cone"}), "b");  // volumes 1, 6, 2, 5: at least the median (5)
  EXPECT_EQ(Matcher().Closest(w_.Of({"the", "big", "cone"})).reason, "large");
  // A colour no object shows as its main one: the objects showing most of it.
  std::vector<ObjectTraits> t = traits_;
  t[2].colours = {{"red", 0.6}, {"yellow", 0.4}};
  const GroundedMatcher m(refs_, groups_, {"a", "b", "c", "d"}, t);
  EXPECT_EQ(m.Closest(w_.Of({"the", "yellow", "cone"})).group, "c");
}

TEST_F(GroundedMatchTest, TheRelationDecidesByTheLandmarksPlaces) {
  // Cones at x = 0, 1, 4; the ball at 2.
  EXPECT_EQ(Group({"the", "cone", "next", "to", "the", "ball"}), "b");
  EXPECT_EQ(Group({"the", "cone", "next", "to", "the", "green", "thing"}), "b");
  EXPECT_EQ(Group({"the", "cone", "between", "the", "ball", "and", "the", "dotted", "cone"}), "b");  // 1 from [2, 4]
  // Between the striped cone (0) and the ball (2): the plain cone (1), not the dotted one (4).
  EXPECT_EQ(Group({"the", "cone", "between", "the", "striped", "cone", "and", "the", "ball"}), "b");
  // A landmark is not its own target: the cone next to the plain cone is another cone (a, at 1 from it).
  EXPECT_EQ(Group({"the", "cone", "next", "to", "the", "plain", "cone"}), "a");
  const GroundedMatcher::Match m = Matcher().Closest(w_.Of({"the", "cone", "next", "to", "the", "ball"}));
  EXPECT_EQ(m.reason, "next d (nearest of 3)");
  // A landmark nothing answers to (no object shows pink) places nothing.
  EXPECT_EQ(Matcher().Closest(w_.Of({"the", "cone", "next", "to", "the", "pink", "thing"})).reason, "words");
}

TEST_F(GroundedMatchTest, SynonymsAndTheNounComeBeforeTheOtherWords) {
  EXPECT_EQ(Group({"the", "sphere"}), "d");  // no phrasing says "sphere"
  EXPECT_EQ(Group({"the", "sphere"}, false), "d");
  // "plain" is a's word, but the noun is the ball's.
  EXPECT_EQ(Group({"the", "plain", "ball"}), "d");
  EXPECT_EQ(Group({"the", "plain", "ball"}, false), "d");
  // The other words by how many are held: "striped" is a's.
  EXPECT_EQ(Group({"the", "striped", "cone"}), "a");
  EXPECT_EQ(Group({"the", "thing", "with", "stripes"}), "a");  // "with" ends the noun phrase; stripes = striped
}

TEST_F(GroundedMatchTest, WithoutTraitsTheWordsAloneAnswer) {
  // No heights: "tallest" says nothing and the cones' phrasings are alike; a ball
  // is never the answer for "cone", and colour words are words like others.
  EXPECT_NE(Group({"the", "tallest", "cone"}, false), "d");
  EXPECT_EQ(Matcher(false).Closest(w_.Of({"the", "tallest", "cone"})).reason, "words");
  EXPECT_NE(Group({"the", "cone", "next", "to", "the", "ball"}, false), "d");
  // An object without traits (empty selection) takes no part in what needs them.
  std::vector<ObjectTraits> t = traits_;
  t[1] = ObjectTraits{};
  const GroundedMatcher m(refs_, groups_, {"a", "b", "c", "d"}, t);
  EXPECT_EQ(m.Closest(w_.Of({"the", "tallest", "cone"})).group, "c");
}

}  // namespace
}  // namespace carf::text
