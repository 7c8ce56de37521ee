// The phrase matcher (text/phrase_match.h): BERTScore F1 against a naive
// loop of its definition, a reference matching itself, the head rule, the
// group mean deciding over a single close phrase, and a landmark that does
// not pull the match.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <set>

#include "carf/text/phrase_match.h"
#include "phrase_words.h"

namespace carf::text {
namespace {

using testing::Words;

// BERTScore F1 written out: idf over the references, head weights, greedy cosines.
double NaiveF1(const Phrase& a, const Phrase& b, const std::vector<Phrase>& refs) {
  auto weight = [&](const Phrase& p, size_t k) {
    size_t df = 0;
    for (const Phrase& r : refs) df += std::set<std::string>(r.pieces.begin(), r.pieces.end()).count(p.pieces[k]);
    const double n = static_cast<double>(refs.size());
    return (df == 0 ? std::log(n + 1) : std::log((n + 1) / (static_cast<double>(df) + 1))) * p.head[k];
  };
  auto side = [&](const Phrase& x, const Phrase& y) {
    double num = 0, den = 0;
    std::vector<double> w;
    for (size_t i = 0; i < x.pieces.size(); ++i) w.push_back(weight(x, i));
    double total = 0;
    for (double v : w) total += v;
    for (size_t i = 0; i < x.pieces.size(); ++i) {
      double best = -2;
      for (size_t j = 0; j < y.pieces.size(); ++j) {
        double dot = 0;
        for (Eigen::Index d = 0; d < x.states.cols(); ++d) {
          dot += static_cast<double>(x.states(static_cast<Eigen::Index>(i), d)) * y.states(static_cast<Eigen::Index>(j), d);
        }
        best = std::max(best, dot);
      }
      const double wi = total > 0 ? w[i] : 1.0;
      num += wi * best;
      den += wi;
    }
    return num / den;
  };
  const double r = side(a, b), p = side(b, a);
  return 2 * r * p / (r + p);
}

TEST(PhraseMatchTest, SimilarityIsBertScoreF1AndAReferenceMatchesItself) {
  Words w(16);
  std::vector<Phrase> refs = {w.Of({"the", "red", "chair"}, 0.3f), w.Of({"the", "wooden", "table"}, 0.3f),
                              w.Of({"the", "chair", "near", "the", "window"}, 0.3f), w.Of({"the", "lamp"}, 0.3f)};
  const PhraseMatcher m(refs, {"chair", "table", "chair", "lamp"});
  for (size_t k = 0; k < refs.size(); ++k) EXPECT_NEAR(m.Similarity(refs[k], k), 1.0, 1e-6) << k;
  const Phrase q = w.Of({"a", "red", "wooden", "chair", "by", "the", "lamp"}, 0.3f);
  for (size_t k = 0; k < refs.size(); ++k) EXPECT_NEAR(m.Similarity(q, k), NaiveF1(q, refs[k], refs), 1e-5) << k;
}

TEST(PhraseMatchTest, PiecesAfterTheFirstRelationWordWeighNothing) {
  Words w(8);
  const Phrase p = w.Of({"the", "cup", "next", "to", "the", "plate"});
  EXPECT_EQ(p.head, (std::vector<float>{1, 1, 0, 0, 0, 0}));
  const Phrase q = w.Of({"on", "the", "left", "of", "the", "plate"});  // starts with one: kept until the next
  EXPECT_EQ(q.head, (std::vector<float>{1, 1, 1, 0, 0, 0}));
  for (Eigen::Index r = 0; r < p.states.rows(); ++r) EXPECT_NEAR(p.states.row(r).norm(), 1.0f, 1e-5f);
}

TEST(PhraseMatchTest, TheLandmarkDoesNotPullAndTheGroupMeanDecides) {
  Words w(32);
  const std::vector<Phrase> refs = {w.Of({"the", "cup"}), w.Of({"the", "white", "cup"}), w.Of({"the", "plate"}),
                                    w.Of({"the", "large", "plate"})};
  const PhraseMatcher m(refs, {"cup", "cup", "plate", "plate"});
  // Without the head rule "plate" would match the plate's phrasings as well as "cup" the cup's.
  const PhraseMatcher::Match a = m.Closest(w.Of({"the", "cup", "next", "to", "the", "large", "plate"}));
  EXPECT_EQ(a.group, "cup");
  EXPECT_EQ(a.reference, 0u);  // "the cup": every head piece found, nothing extra
  // One plate phrase is closest, but the cup's phrasings are closer on average.
  const std::vector<Phrase> refs2 = {w.Of({"the", "white", "mug", "cup"}), w.Of({"the", "white", "cup"}),
                                     w.Of({"the", "white", "mug"}), w.Of({"the", "dish"})};
  const PhraseMatcher m2(refs2, {"cup", "cup", "plate", "plate"});
  const Phrase q = w.Of({"the", "white", "mug"});
  std::vector<double> s;
  for (size_t k = 0; k < 4; ++k) s.push_back(m2.Similarity(q, k));
  ASSERT_GT(s[2], std::max(s[0], s[1]));  // a plate phrase is the closest one ...
  ASSERT_GT(s[0] + s[1], s[2] + s[3]);    // ... but the cups win on the mean
  const PhraseMatcher::Match b = m2.Closest(q);
  EXPECT_EQ(b.group, "cup");
  EXPECT_EQ(b.reference, s[1] > s[0] ? 1u : 0u);
  EXPECT_NEAR(b.group_score, (s[0] + s[1]) / 2, 1e-12);
}

}  // namespace
}  // namespace carf::text
