// Lifted votes (docs/refer.md, "The lift"): the pseudo masks of a query taken
// back onto the Gaussians in closed form, without training (the idea of
// FlashSplat, ECCV 2024). Over the query's masked training views V_q, for
// each Gaussian i with compositing weight w_i(p) in pixel p:
//
//   support c_i = sum_{v in V_q} sum_p w_i(p)
//   vote    t_i = sum_{v in V_q} sum_p w_i(p) M_v(p) / c_i   (0 where c_i = 0)
//
// with M_v the soft pseudo mask (0..255 -> 0..1). t_i is the share of the
// Gaussian's rendered weight that fell inside the query's masks. The label
// rule is FlashSplat's: a Gaussian is the object when more of its weight fell
// inside the masks than outside (t_i > 0.5); a Gaussian no masked view sees
// is background.
//
// The votes are used three ways: as a result of their own (carf_train
// --method lift, rendered like a field's logits), as the target of the
// field's warm start, and as a per-Gaussian loss term during training.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "carf/refer/train_options.h"
#include "carf/refer/trainer.h"
#include "carf/refer/view_renderer.h"

namespace carf::refer {

// The label threshold on t (FlashSplat: the larger share of the weight wins).
inline constexpr float kLiftThreshold = 0.5f;

struct QueryVotes {
  std::vector<float> vote;     // N, t_i in [0, 1]
  std::vector<float> support;  // N, c_i >= 0 (pixels' worth of weight)
  std::vector<float> logit;    // N, fitted logits (FitLiftLogits); empty: the label rule's +-1
  double total_support() const;
};

// Votes of every query of `set` (parallel to set.queries; a query without
// masks gets all zeros), from one back-projection per training view with all
// the view's masks as channels. `renderer` serves set.views (captured weights
// or the rasterizer). Error naming the query when a vote is not finite.
// With `weights`, each mask's terms are scaled by its weight.
std::vector<QueryVotes> ComputeLiftVotes(const TrainingSet& set, ViewRenderer& renderer,
                                         const std::vector<std::vector<float>>* weights = nullptr);

// The lift's per-Gaussian logit: the fitted logits when there are some, else
// +1 for the object (t > threshold) and -1 for the rest; rendered, a pixel is
// the object where the object's Gaussians carry more weight than the others.
std::vector<float> LiftLogits(const QueryVotes& votes);

// Per query, a weight per mask (parallel to its mask_views).
using MaskWeights = std::vector<std::vector<float>>;

// Per training view, the masks on it as (query, index into its masks): what
// one pass over the views renders or back-projects together.
std::vector<std::vector<std::pair<size_t, size_t>>> MasksByView(const TrainingSet& set);

// The lift as configured (LiftOptions, train_options.h): the votes; then
// `revote` rounds of the votes again with each mask weighted by its agreement
// with the last round's (MaskAgreements: a mask on a distractor, or one that
// missed the object, agrees little and counts little); the queries of one
// object pooled (PoolVotesByObject); the fit (FitLiftLogits).
std::vector<QueryVotes> Lift(const TrainingSet& set, ViewRenderer& renderer, const LiftOptions& options);

// Per query and mask, LiftMaskAgreement of the votes, every query masked on a
// view rendered together.
MaskWeights MaskAgreements(const std::vector<QueryVotes>& votes, const TrainingSet& set, ViewRenderer& renderer);

// The queries of one object (TrainQuery::object) take the votes of all their
// masks together: t = sum of their w M over the sum of their w, c the sum of
// their supports. Phrasings of an object then answer alike, and a phrasing
// whose segmenter failed borrows the evidence of the others.
void PoolVotesByObject(const TrainingSet& set, std::vector<QueryVotes>* votes);

// The fit of the lift (--lift-fit): starting from the label rule's +-1, each
// query's per-Gaussian logits m are moved by Adam to lower the mean over its
// masked views of the pixels' BCE between the rendered logit
// sum_i w_i(p) m_i and the pseudo mask. For one query that objective is
// convex in m (a BCE of a linear map): a Gaussian whose weight straddles the
// mask's edge gets the share that reproduces the edge, which +-1 cannot. It
// also follows the masks' errors: docs/refer.md has the measurements (it
// helps with clean masks, not with the sample's pseudo masks). Gaussians no
// masked view sees keep -1. Fills every supported query's `logit`; returns
// the objective before each step.
std::vector<double> FitLiftLogits(const TrainingSet& set, ViewRenderer& renderer, int steps, double lr,
                                  std::vector<QueryVotes>* votes);

// The intersection over union of the lift's render in `view` (logit >= 0 on
// covered pixels) with the query's pseudo mask there (>= 128): how well the
// 2D segmenter's mask agrees with what the votes of all views say.
double LiftMaskAgreement(const QueryVotes& votes, int view, const std::vector<uint8_t>& mask,
                         ViewRenderer& renderer);

// The vote terms' targets (trainer.h): per query, its supported Gaussians
// (c > 0), their votes, and weights of mean 1 in proportion to each
// Gaussian's support; `balanced`: so that the selected Gaussians (t > 0.5)
// and the others weigh half each.
std::vector<VoteTarget> MakeVoteTargets(const std::vector<QueryVotes>& votes, bool balanced);

// The per-Gaussian features' warm start (--init-features votes): each
// Gaussian's row of the vote matrix (t over the queries, 0 where a query has
// no support) projected on the matrix's `dim` leading principal directions,
// each column scaled to unit standard deviation. Gaussians of one object then
// start with one feature vector, whatever phrasing names it; columns past the
// number of queries are 0. features: N x dim, row-major.
void FeaturesFromVotes(const std::vector<VoteTarget>& targets, size_t num_gaussians, int dim, float* features);

// Fills every query's `agreement` (trainer.h) with LiftMaskAgreement per masked view.
void MeasureMaskAgreement(const std::vector<QueryVotes>& votes, ViewRenderer& renderer, TrainingSet* set);

// The trainer's renderer with the vote terms' "views": ids below num_views
// are `views`' own; id num_views + q renders query q's vote target, the
// logits gathered at its Gaussians (and scattered back in Backward).
class VoteViews : public LogitRenderer<float> {
 public:
  VoteViews(LogitRenderer<float>& views, size_t num_views, const std::vector<VoteTarget>& targets,
            size_t num_gaussians)
      : views_(&views), num_views_(num_views), targets_(&targets), num_gaussians_(num_gaussians) {}
  size_t Pixels(int view) const override;
  void Render(int view, const float* logits, std::vector<float>* image) override;
  void Backward(int view, const float* dimage, std::vector<float>* dlogits) override;

 private:
  const VoteTarget* Target(int view) const;
  LogitRenderer<float>* views_;
  size_t num_views_;
  const std::vector<VoteTarget>* targets_;
  size_t num_gaussians_;
};

}  // namespace carf::refer
