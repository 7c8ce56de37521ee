// Phrases for the matcher tests: every word a fixed random direction,
// perturbed per occurrence (its context), without a text model.
#pragma once

#include <map>
#include <random>
#include <string>
#include <vector>

#include "carf/text/phrase_match.h"

namespace carf::text::testing {

// An embedding of `words` ([CLS] and [SEP] added) with the given word states.
inline TextEmbedding Embedding(const std::vector<std::string>& words, const RowMatrixXf& states) {
  TextEmbedding e;
  e.tokens = {"[CLS]"};
  e.tokens.insert(e.tokens.end(), words.begin(), words.end());
  e.tokens.push_back("[SEP]");
  e.ids.assign(e.tokens.size(), 0);
  e.token_states = RowMatrixXf::Zero(static_cast<Eigen::Index>(e.tokens.size()), states.cols());
  e.token_states.middleRows(1, states.rows()) = states;
  return e;
}

// Every word a fixed random direction, perturbed per occurrence (context).
class Words {
 public:
  explicit Words(int dim) : dim_(dim) {}
  Phrase Of(const std::vector<std::string>& words, float noise = 0.0f) {
    RowMatrixXf s(static_cast<Eigen::Index>(words.size()), dim_);
    std::normal_distribution<float> n;
    for (size_t k = 0; k < words.size(); ++k) {
      auto [it, fresh] = dirs_.try_emplace(words[k], Eigen::RowVectorXf(dim_));
      if (fresh) for (int d = 0; d < dim_; ++d) it->second[d] = n(rng_);
      s.row(static_cast<Eigen::Index>(k)) = it->second;
      for (int d = 0; d < dim_; ++d) s(static_cast<Eigen::Index>(k), d) += noise * n(rng_);
    }
    return PhraseOf(Embedding(words, s));
  }

 private:
  int dim_;
  std::mt19937 rng_{7};
  std::map<std::string, Eigen::RowVectorXf> dirs_;
};

}  // namespace carf::text::testing
