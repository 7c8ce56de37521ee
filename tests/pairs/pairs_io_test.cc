#include "carf/pairs/pairs_io.h"

#include <sstream>

#include <gtest/gtest.h>

#include "carf/core/error.h"

namespace carf::pairs {
namespace {

CovisibilityGraph SmallGraph() {
  CovisibilityGraph g;
  g.views = {{1, "a.jpg", 10}, {2, "b.jpg", 4}, {3, "with space.jpg", 4}};
  g.pairs = {{0, 1, 4}, {0, 2, 1}, {1, 2, 3}};
  return g;
}

TEST(PairsTsv, ExactTextAndRoundTrip) {
  const CovisibilityGraph g = SmallGraph();
  PairMiningOptions opt;
  const MinedPairs m = MinePairs(g, opt);
  std::ostringstream out;
  WritePairsTsv(g, m, out);
  EXPECT_EQ(out.str(),
            "view_a\tview_b\toverlap\tshared_points\toverlap_min\tjaccard\n"
            "a.jpg\tb.jpg\t1\t4\t1\t0.4\n"
            "b.jpg\twith space.jpg\t0.75\t3\t0.75\t0.6\n");
  std::istringstream in(out.str());
  const std::vector<PairRow> rows = ReadPairsTsv(in);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].view_b, "with space.jpg");
  EXPECT_EQ(rows[0].shared_points, 4u);
  EXPECT_EQ(rows[0].jaccard, m.pairs[0].jaccard);  // shortest round-trip form: exact
  EXPECT_EQ(rows[1].overlap, m.pairs[1].score);
}

TEST(PairsTsv, OverlapColumnFollowsMetric) {
  const CovisibilityGraph g = SmallGraph();
  PairMiningOptions opt;
  opt.metric = OverlapMetric::kJaccard;
  const MinedPairs m = MinePairs(g, opt);
  std::ostringstream out;
  WritePairsTsv(g, m, out);
  std::istringstream in(out.str());
  for (const PairRow& row : ReadPairsTsv(in)) EXPECT_EQ(row.overlap, row.jaccard);
}

TEST(PairsTsv, UnpairedTable) {
  CovisibilityGraph g = SmallGraph();
  g.views.push_back({4, "lonely.jpg", 0});
  const MinedPairs m = MinePairs(g, PairMiningOptions{});
  std::ostringstream out;
  WriteUnpairedTsv(g, m, out);
  EXPECT_EQ(out.str(), "view\treason\tnum_points\tbest_overlap\nlonely.jpg\tno_observations\t0\t0\n");
}

TEST(PairsTsv, RejectsNamesThatBreakTheFormat) {
  CovisibilityGraph g = SmallGraph();
  g.views[0].name = "bad\tname.jpg";
  const MinedPairs m = MinePairs(g, PairMiningOptions{});
  std::ostringstream out;
  EXPECT_THROW(WritePairsTsv(g, m, out), InputError);
}

TEST(PairsTsv, ReadErrorsNameTheLine) {
  const std::string header = std::string(kPairsHeader) + "\n";
  const auto read_error = [](const std::string& text) -> std::string {
    std::istringstream in(text);
    try {
      ReadPairsTsv(in, "p.tsv");
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(read_error("").find("empty"), std::string::npos);
  EXPECT_NE(read_error("a\tb\n").find("p.tsv:1"), std::string::npos);
  EXPECT_NE(read_error(header + "a\tb\t0.5\t3\n").find("p.tsv:2"), std::string::npos);
  EXPECT_NE(read_error(header + "a\tb\t0.5\t3\t0.5\t0.2\na\tb\tx\t3\t0.5\t0.2\n").find("p.tsv:3"),
            std::string::npos);
  EXPECT_NE(read_error(header + "a\tb\t0.5\t-3\t0.5\t0.2\n").find("point count"), std::string::npos);
  std::istringstream ok(header + "\n");
  EXPECT_TRUE(ReadPairsTsv(ok).empty());
}

}  // namespace
}  // namespace carf::pairs
