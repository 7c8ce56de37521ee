#include "carf/text/phrase_match.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "carf/core/error.h"

namespace carf::text {

Phrase PhraseOf(const TextEmbedding& e) {
  Phrase p;
  CARF_ASSERT(e.num_tokens() >= 2);
  p.pieces.assign(e.tokens.begin() + 1, e.tokens.end() - 1);
  p.states = e.WordStates();
  for (Eigen::Index r = 0; r < p.states.rows(); ++r) p.states.row(r) /= std::max(p.states.row(r).norm(), 1e-12f);
  bool tail = false;
  for (size_t k = 0; k < p.pieces.size(); ++k) {
    // A relation word ends the head, unless nothing came before it.
    if (k > 0 && std::find(kRelationWords.begin(), kRelationWords.end(), p.pieces[k]) != kRelationWords.end()) tail = true;
    p.head.push_back(tail ? 0.0f : 1.0f);
  }
  return p;
}

PhraseMatcher::PhraseMatcher(std::vector<Phrase> references, std::vector<std::string> groups)
    : references_(std::move(references)), groups_(std::move(groups)) {
  CARF_ASSERT(!references_.empty() && references_.size() == groups_.size());
  // Document frequency of each piece over the references, smoothed as BERTScore's.
  std::map<std::string, size_t> df;
  for (const Phrase& p : references_) {
    for (const std::string& piece : std::set<std::string>(p.pieces.begin(), p.pieces.end())) ++df[piece];
  }
  const double n = static_cast<double>(references_.size());
  for (const auto& [piece, count] : df) idf_.emplace_back(piece, std::log((n + 1) / (static_cast<double>(count) + 1)));
  for (const Phrase& p : references_) reference_weights_.push_back(Weights(p));
}

double PhraseMatcher::Idf(const std::string& piece) const {
  const auto it = std::lower_bound(idf_.begin(), idf_.end(), piece,
                                   [](const auto& e, const std::string& s) { return e.first < s; });
  if (it != idf_.end() && it->first == piece) return it->second;
  return std::log(static_cast<double>(references_.size()) + 1);  // a piece no reference has
}

std::vector<double> PhraseMatcher::Weights(const Phrase& p) const {
  std::vector<double> w(p.pieces.size());
  double sum = 0;
  for (size_t k = 0; k < w.size(); ++k) {
    w[k] = Idf(p.pieces[k]) * static_cast<double>(p.head[k]);
    sum += w[k];
  }
  if (!(sum > 0)) std::fill(w.begin(), w.end(), 1.0);
  return w;
}

double PhraseMatcher::Similarity(const Phrase& a, size_t k) const { return Similarity(a, Weights(a), k); }

double PhraseMatcher::Similarity(const Phrase& a, const std::vector<double>& wa, size_t k) const {
  const Phrase& b = references_[k];
  if (a.pieces.empty() || b.pieces.empty()) return 0;
  const Eigen::MatrixXf cos = a.states * b.states.transpose();
  const std::vector<double>& wb = reference_weights_[k];
  // Recall: a's pieces found in b; precision: b's pieces found in a.
  double recall = 0, precision = 0, sa = 0, sb = 0;
  for (Eigen::Index i = 0; i < cos.rows(); ++i) {
    recall += wa[static_cast<size_t>(i)] * static_cast<double>(cos.row(i).maxCoeff());
    sa += wa[static_cast<size_t>(i)];
  }
  for (Eigen::Index j = 0; j < cos.cols(); ++j) {
    precision += wb[static_cast<size_t>(j)] * static_cast<double>(cos.col(j).maxCoeff());
    sb += wb[static_cast<size_t>(j)];
  }
  recall /= sa;
  precision /= sb;
  return recall + precision > 0 ? 2 * recall * precision / (recall + precision) : 0.0;
}

PhraseMatcher::Match PhraseMatcher::Closest(const Phrase& a) const { return Closest(a, {}); }

PhraseMatcher::Match PhraseMatcher::Closest(const Phrase& a, const std::vector<std::string>& allowed) const {
  std::vector<double> sim(references_.size(), -1e300);
  std::map<std::string, std::pair<double, size_t>> by_group;
  const std::vector<double> wa = Weights(a);
  for (size_t k = 0; k < references_.size(); ++k) {
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), groups_[k]) == allowed.end()) continue;
    sim[k] = Similarity(a, wa, k);
    auto& [sum, count] = by_group[groups_[k]];
    sum += sim[k];
    ++count;
  }
  Match m;
  m.group_score = -1e300;
  for (const auto& [group, v] : by_group) {  // ties: the first group by name
    const double mean = v.first / static_cast<double>(v.second);
    if (mean > m.group_score) m.group_score = mean, m.group = group;
  }
  m.score = -1e300;
  for (size_t k = 0; k < references_.size(); ++k) {
    if (groups_[k] == m.group && sim[k] > m.score) m.score = sim[k], m.reference = k;
  }
  return m;
}

}  // namespace carf::text
