// The scored rows of an evaluation and their aggregation: per query, over
// queries, over objects and per language level (docs/eval.md, Metrics).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "carf/eval/cross_view.h"
#include "carf/eval/language_level.h"
#include "carf/eval/mask_metrics.h"

namespace carf::eval {

struct QueryInfo {
  std::string id, text, object;  // object: the query's own id when the queries name none
  LanguageLevel level = LanguageLevel::kNoun;
};

struct ViewScore {
  std::string query, view;
  MaskCounts counts;
};

struct PairScore {
  std::string query, view_a, view_b;
  CrossViewScore score;
};

struct QueryAggregate {
  size_t views = 0;
  double miou = 0, precision = 0, recall = 0;  // means over the query's views
};

// Per query id over its rows (queries without rows are absent).
std::map<std::string, QueryAggregate> AggregateByQuery(const std::vector<ViewScore>& rows);

// Mean of the queries' mIoU; 0 without queries.
double MeanOverQueries(const std::map<std::string, QueryAggregate>& per_query);
// Mean over objects of the mean of their queries' mIoU.
double MeanOverObjects(const std::map<std::string, QueryAggregate>& per_query, const std::vector<QueryInfo>& queries);
// Mean of the queries' mIoU per level (levels without queries absent).
std::map<LanguageLevel, double> MeanByLevel(const std::map<std::string, QueryAggregate>& per_query,
                                            const std::vector<QueryInfo>& queries);

struct PairAggregate {
  size_t pairs = 0;
  double gv_iou = 0, pearson = 0;
};
std::map<std::string, PairAggregate> AggregatePairs(const std::vector<PairScore>& pairs);

}  // namespace carf::eval
