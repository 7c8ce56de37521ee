#include "carf/refer/lift.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "carf/core/error.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

double QueryVotes::total_support() const {
  double s = 0;
  for (float c : support) s += c;
  return s;
}

std::vector<QueryVotes> ComputeLiftVotes(const TrainingSet& set, ViewRenderer& renderer) {
  const size_t n = static_cast<size_t>(set.positions.rows());
  const size_t nq = set.queries.size();
  std::vector<QueryVotes> votes(nq);
  for (QueryVotes& v : votes) {
    v.vote.assign(n, 0.0f);     // holds sum w M until the division below
    v.support.assign(n, 0.0f);
  }
  // Per view, the masks that fall on it: (query, index into its masks).
  std::vector<std::vector<std::pair<size_t, size_t>>> on_view(set.views.size());
  for (size_t q = 0; q < nq; ++q) {
    const TrainQuery& tq = set.queries[q];
    for (size_t k = 0; k < tq.mask_views.size(); ++k) on_view[static_cast<size_t>(tq.mask_views[k])].emplace_back(q, k);
  }
  // One back-projection per view and chunk of masks: channel 0 all ones (the
  // support, shared by every query masked here), then the masks.
  constexpr size_t kMasksPerChunk = static_cast<size_t>(splat::kMaxChannels) - 1;
  std::vector<float> images, out;
  for (size_t v = 0; v < set.views.size(); ++v) {
    const auto& masks_here = on_view[v];
    const size_t pixels = set.views[v].pixels();
    for (size_t first = 0; first < masks_here.size(); first += kMasksPerChunk) {
      const size_t count = std::min(kMasksPerChunk, masks_here.size() - first);
      const size_t channels = count + 1;
      images.assign(channels * pixels, 1.0f);
      for (size_t c = 0; c < count; ++c) {
        const auto [q, k] = masks_here[first + c];
        const std::vector<uint8_t>& mask = set.queries[q].masks[k];
        CARF_ASSERT(mask.size() == pixels);
        float* plane = images.data() + (c + 1) * pixels;
        for (size_t p = 0; p < pixels; ++p) plane[p] = static_cast<float>(mask[p]) * (1.0f / 255.0f);
      }
      renderer.Backproject(static_cast<int>(v), images.data(), static_cast<int>(channels), &out);
      CARF_ASSERT(out.size() == n * channels);
      for (size_t c = 0; c < count; ++c) {
        QueryVotes& qv = votes[masks_here[first + c].first];
        for (size_t i = 0; i < n; ++i) {
          qv.support[i] += out[i * channels];
          qv.vote[i] += out[i * channels + 1 + c];
        }
      }
    }
  }
  for (size_t q = 0; q < nq; ++q) {
    QueryVotes& qv = votes[q];
    for (size_t i = 0; i < n; ++i) {
      const float c = qv.support[i];
      const float t = c > 0 ? std::clamp(qv.vote[i] / c, 0.0f, 1.0f) : 0.0f;
      if (!std::isfinite(c) || !std::isfinite(qv.vote[i])) {
        ThrowError("lift: query {} (\"{}\") has a non-finite vote at Gaussian {}", set.queries[q].id,
                   set.queries[q].text, i);
      }
      qv.vote[i] = t;
    }
  }
  return votes;
}

std::vector<float> LiftLogits(const QueryVotes& votes) {
  std::vector<float> logits(votes.vote.size());
  for (size_t i = 0; i < logits.size(); ++i) {
    logits[i] = votes.support[i] > 0 && votes.vote[i] > kLiftThreshold ? 1.0f : -1.0f;
  }
  return logits;
}

double LiftMaskAgreement(const QueryVotes& votes, int view, const std::vector<uint8_t>& mask,
                         ViewRenderer& renderer) {
  const std::vector<float> logits = LiftLogits(votes);
  std::vector<float> image;
  renderer.Render(view, logits.data(), &image);
  CARF_ASSERT(image.size() == mask.size());
  size_t inter = 0, uni = 0;
  for (size_t p = 0; p < image.size(); ++p) {
    const bool a = image[p] > 0, b = mask[p] >= 128;
    inter += a && b;
    uni += a || b;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

std::vector<VoteTarget> MakeVoteTargets(const std::vector<QueryVotes>& votes, bool balanced) {
  std::vector<VoteTarget> targets(votes.size());
  for (size_t q = 0; q < votes.size(); ++q) {
    const QueryVotes& v = votes[q];
    VoteTarget& t = targets[q];
    double inside = 0, outside = 0;  // support of the Gaussians the lift selects, and of the rest
    for (size_t i = 0; i < v.support.size(); ++i) {
      if (v.support[i] <= 0) continue;
      t.ids.push_back(static_cast<uint32_t>(i));
      t.vote.push_back(v.vote[i]);
      t.weight.push_back(v.support[i]);
      const bool selected = v.vote[i] > kLiftThreshold;
      t.selected += selected;
      (selected ? inside : outside) += v.support[i];
    }
    // Balanced, each side carries half of the weight: an object is a few per
    // cent of the support, and weighted by support alone the fit that says
    // "not the object" everywhere is within a few per cent of the best.
    const double sides = (inside > 0 ? 1.0 : 0.0) + (outside > 0 ? 1.0 : 0.0);
    const double n = static_cast<double>(t.ids.size());
    for (size_t k = 0; k < t.ids.size(); ++k) {
      const double side = !balanced ? inside + outside : t.vote[k] > kLiftThreshold ? inside : outside;
      t.weight[k] = static_cast<float>(t.weight[k] / side * n / (balanced ? sides : 1.0));
    }
  }
  return targets;
}

void FeaturesFromVotes(const std::vector<VoteTarget>& targets, size_t num_gaussians, int dim, float* features) {
  const Eigen::Index n = static_cast<Eigen::Index>(num_gaussians), nq = static_cast<Eigen::Index>(targets.size());
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(n, nq);
  for (Eigen::Index q = 0; q < nq; ++q) {
    const VoteTarget& t = targets[static_cast<size_t>(q)];
    for (size_t k = 0; k < t.ids.size(); ++k) x(t.ids[k], q) = t.vote[k];
  }
  if (n > 0) x.rowwise() -= x.colwise().mean();
  // Principal directions: eigenvectors of the Q x Q scatter, largest first
  // (Eigen returns them in increasing order).
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(x.transpose() * x);
  const Eigen::Index k = std::min<Eigen::Index>(dim, nq);
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> f(features, n, dim);
  f.setZero();
  for (Eigen::Index c = 0; c < k; ++c) {
    const Eigen::VectorXd proj = x * eig.eigenvectors().col(nq - 1 - c);
    const double sd = n > 1 ? std::sqrt(proj.squaredNorm() / static_cast<double>(n)) : 0.0;
    if (sd > 0) f.col(c) = (proj / sd).cast<float>();
  }
}

void MeasureMaskAgreement(const std::vector<QueryVotes>& votes, ViewRenderer& renderer, TrainingSet* set) {
  CARF_ASSERT(votes.size() == set->queries.size());
  for (size_t q = 0; q < votes.size(); ++q) {
    TrainQuery& tq = set->queries[q];
    tq.agreement.clear();
    for (size_t k = 0; k < tq.mask_views.size(); ++k) {
      tq.agreement.push_back(static_cast<float>(LiftMaskAgreement(votes[q], tq.mask_views[k], tq.masks[k], renderer)));
    }
  }
}

const VoteTarget* VoteViews::Target(int view) const {
  if (view < 0 || static_cast<size_t>(view) < num_views_) return nullptr;
  const size_t q = static_cast<size_t>(view) - num_views_;
  CARF_ASSERT(q < targets_->size());
  return &(*targets_)[q];
}

size_t VoteViews::Pixels(int view) const {
  const VoteTarget* t = Target(view);
  return t ? t->ids.size() : views_->Pixels(view);
}

void VoteViews::Render(int view, const float* logits, std::vector<float>* image) {
  const VoteTarget* t = Target(view);
  if (!t) return views_->Render(view, logits, image);
  image->resize(t->ids.size());
  for (size_t k = 0; k < t->ids.size(); ++k) (*image)[k] = logits[t->ids[k]];
}

void VoteViews::Backward(int view, const float* dimage, std::vector<float>* dlogits) {
  const VoteTarget* t = Target(view);
  if (!t) return views_->Backward(view, dimage, dlogits);
  dlogits->assign(num_gaussians_, 0.0f);
  for (size_t k = 0; k < t->ids.size(); ++k) (*dlogits)[t->ids[k]] = dimage[k];
}

}  // namespace carf::refer
