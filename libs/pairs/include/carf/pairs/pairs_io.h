// pairs/pairs.tsv and pairs/unpaired.tsv (docs/pairs.md).
//
// pairs.tsv: a header row, then one row per kept pair (view_a < view_b by
// view index, i.e. image id order), tab separated:
//   view_a  view_b  overlap  shared_points  overlap_min  jaccard
// view_a/view_b are image names; `overlap` is the score of the metric used
// for mining (so a consumer can filter by it directly); shared_points is
// |P_a ∩ P_b| (database inliers in the fallback). Scores are written in the
// shortest form that reads back to the same double.
//
// unpaired.tsv: a header row, then one row per view without a partner:
//   view  reason  num_points  best_overlap
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "carf/pairs/covisibility_graph.h"
#include "carf/pairs/pair_mining.h"

namespace carf::pairs {

inline constexpr const char* kPairsHeader = "view_a\tview_b\toverlap\tshared_points\toverlap_min\tjaccard";
inline constexpr const char* kUnpairedHeader = "view\treason\tnum_points\tbest_overlap";

// Throws InputError when an image name contains a tab or a line break.
void WritePairsTsv(const CovisibilityGraph& graph, const MinedPairs& mined, std::ostream& out);
void WriteUnpairedTsv(const CovisibilityGraph& graph, const MinedPairs& mined, std::ostream& out);

// One row of pairs.tsv as read back (for the trainer).
struct PairRow {
  std::string view_a;
  std::string view_b;
  double overlap = 0.0;
  uint32_t shared_points = 0;
  double overlap_min = 0.0;
  double jaccard = 0.0;
};

// Throws InputError naming `source` and the line for a missing header,
// wrong column count or unparsable number.
std::vector<PairRow> ReadPairsTsv(std::istream& in, const std::string& source = "pairs.tsv");

}  // namespace carf::pairs
