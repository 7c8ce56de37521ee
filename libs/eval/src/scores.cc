#include "carf/eval/scores.h"

namespace carf::eval {

std::map<std::string, QueryAggregate> AggregateByQuery(const std::vector<ViewScore>& rows) {
  std::map<std::string, QueryAggregate> out;
  for (const ViewScore& r : rows) {
    QueryAggregate& a = out[r.query];
    ++a.views;
    a.miou += r.counts.IoU();
    a.precision += r.counts.Precision();
    a.recall += r.counts.Recall();
  }
  for (auto& [id, a] : out) {
    const double n = static_cast<double>(a.views);
    a.miou /= n;
    a.precision /= n;
    a.recall /= n;
  }
  return out;
}

double MeanOverQueries(const std::map<std::string, QueryAggregate>& per_query) {
  if (per_query.empty()) return 0.0;
  double s = 0;
  for (const auto& [id, a] : per_query) s += a.miou;
  return s / static_cast<double>(per_query.size());
}

double MeanOverObjects(const std::map<std::string, QueryAggregate>& per_query, const std::vector<QueryInfo>& queries) {
  std::map<std::string, std::pair<double, size_t>> by_object;
  for (const QueryInfo& q : queries) {
    const auto it = per_query.find(q.id);
    if (it == per_query.end()) continue;
    auto& [sum, n] = by_object[q.object];
    sum += it->second.miou;
    ++n;
  }
  if (by_object.empty()) return 0.0;
  double s = 0;
  for (const auto& [object, v] : by_object) s += v.first / static_cast<double>(v.second);
  return s / static_cast<double>(by_object.size());
}

std::map<LanguageLevel, double> MeanByLevel(const std::map<std::string, QueryAggregate>& per_query,
                                            const std::vector<QueryInfo>& queries) {
  std::map<LanguageLevel, std::pair<double, size_t>> acc;
  for (const QueryInfo& q : queries) {
    const auto it = per_query.find(q.id);
    if (it == per_query.end()) continue;
    acc[q.level].first += it->second.miou;
    ++acc[q.level].second;
  }
  std::map<LanguageLevel, double> out;
  for (const auto& [level, v] : acc) out[level] = v.first / static_cast<double>(v.second);
  return out;
}

std::map<std::string, PairAggregate> AggregatePairs(const std::vector<PairScore>& pairs) {
  std::map<std::string, PairAggregate> out;
  for (const PairScore& p : pairs) {
    PairAggregate& a = out[p.query];
    ++a.pairs;
    a.gv_iou += p.score.gv_iou;
    a.pearson += p.score.pearson;
  }
  for (auto& [id, a] : out) {
    a.gv_iou /= static_cast<double>(a.pairs);
    a.pearson /= static_cast<double>(a.pairs);
  }
  return out;
}

}  // namespace carf::eval
