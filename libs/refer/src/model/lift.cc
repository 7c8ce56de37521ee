#include "carf/refer/lift.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "carf/core/error.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

namespace {

// IoU of a rendered logit plane (object where > 0) with a pseudo mask (>= 128)
// of the same size; 1 when both are empty.
double RenderMaskIoU(const float* plane, const std::vector<uint8_t>& mask) {
  size_t inter = 0, uni = 0;
  for (size_t p = 0; p < mask.size(); ++p) {
    const bool a = plane[p] > 0, b = mask[p] >= 128;
    inter += a && b;
    uni += a || b;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

}  // namespace

double QueryVotes::total_support() const {
  double s = 0;
  for (float c : support) s += c;
  return s;
}

std::vector<std::vector<std::pair<size_t, size_t>>> MasksByView(const TrainingSet& set) {
  std::vector<std::vector<std::pair<size_t, size_t>>> on_view(set.views.size());
  for (size_t q = 0; q < set.queries.size(); ++q) {
    const TrainQuery& tq = set.queries[q];
    for (size_t k = 0; k < tq.mask_views.size(); ++k) on_view[static_cast<size_t>(tq.mask_views[k])].emplace_back(q, k);
  }
  return on_view;
}

std::vector<QueryVotes> ComputeLiftVotes(const TrainingSet& set, ViewRenderer& renderer,
                                         const std::vector<std::vector<float>>* weights) {
  const size_t n = static_cast<size_t>(set.positions.rows());
  const size_t nq = set.queries.size();
  std::vector<QueryVotes> votes(nq);
  for (QueryVotes& v : votes) {
    v.vote.assign(n, 0.0f);     // holds sum w M until the division below
    v.support.assign(n, 0.0f);
  }
  const auto on_view = MasksByView(set);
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
        const auto [q, k] = masks_here[first + c];
        QueryVotes& qv = votes[q];
        const float a = weights ? (*weights)[q][k] : 1.0f;
        for (size_t i = 0; i < n; ++i) {
          qv.support[i] += a * out[i * channels];
          qv.vote[i] += a * out[i * channels + 1 + c];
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
  if (!votes.logit.empty()) return votes.logit;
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
  return RenderMaskIoU(image.data(), mask);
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

MaskWeights MaskAgreements(const std::vector<QueryVotes>& votes, const TrainingSet& set, ViewRenderer& renderer) {
  CARF_ASSERT(votes.size() == set.queries.size());
  const size_t n = static_cast<size_t>(set.positions.rows());
  MaskWeights agreement(votes.size());
  const auto on_view = MasksByView(set);
  for (size_t q = 0; q < votes.size(); ++q) agreement[q].assign(set.queries[q].mask_views.size(), 0.0f);
  std::vector<std::vector<float>> logits(votes.size());
  for (size_t q = 0; q < votes.size(); ++q) {
    if (!set.queries[q].mask_views.empty()) logits[q] = LiftLogits(votes[q]);
  }
  constexpr size_t kChunk = static_cast<size_t>(splat::kMaxChannels);
  std::vector<float> values, image;
  for (size_t v = 0; v < set.views.size(); ++v) {
    const size_t pixels = set.views[v].pixels();
    for (size_t first = 0; first < on_view[v].size(); first += kChunk) {
      const size_t count = std::min(kChunk, on_view[v].size() - first);
      values.resize(n * count);
      for (size_t c = 0; c < count; ++c) {
        const std::vector<float>& l = logits[on_view[v][first + c].first];
        for (size_t i = 0; i < n; ++i) values[i * count + c] = l[i];
      }
      renderer.RenderChannels(static_cast<int>(v), values.data(), static_cast<int>(count), &image);
      CARF_ASSERT(image.size() == pixels * count);
      for (size_t c = 0; c < count; ++c) {
        const auto [q, k] = on_view[v][first + c];
        const std::vector<uint8_t>& mask = set.queries[q].masks[k];
        CARF_ASSERT(mask.size() == pixels);
        agreement[q][k] = static_cast<float>(RenderMaskIoU(image.data() + c * pixels, mask));
      }
    }
  }
  return agreement;
}

void MeasureMaskAgreement(const std::vector<QueryVotes>& votes, ViewRenderer& renderer, TrainingSet* set) {
  MaskWeights agreement = MaskAgreements(votes, *set, renderer);
  for (size_t q = 0; q < votes.size(); ++q) set->queries[q].agreement = std::move(agreement[q]);
}

void PoolVotesByObject(const TrainingSet& set, std::vector<QueryVotes>* votes) {
  CARF_ASSERT(votes->size() == set.queries.size());
  const size_t n = static_cast<size_t>(set.positions.rows());
  std::vector<std::vector<size_t>> members(set.objects.size());
  for (size_t q = 0; q < set.queries.size(); ++q) {
    if (!set.queries[q].mask_views.empty()) members[static_cast<size_t>(set.queries[q].object)].push_back(q);
  }
  std::vector<double> num(n), den(n);
  for (const std::vector<size_t>& group : members) {
    if (group.size() < 2) continue;
    std::fill(num.begin(), num.end(), 0.0);
    std::fill(den.begin(), den.end(), 0.0);
    for (size_t q : group) {
      const QueryVotes& v = (*votes)[q];
      for (size_t i = 0; i < n; ++i) {
        num[i] += static_cast<double>(v.vote[i]) * v.support[i];
        den[i] += v.support[i];
      }
    }
    for (size_t q : group) {
      QueryVotes& v = (*votes)[q];
      v.logit.clear();
      for (size_t i = 0; i < n; ++i) {
        v.support[i] = static_cast<float>(den[i]);
        v.vote[i] = den[i] > 0 ? std::clamp(static_cast<float>(num[i] / den[i]), 0.0f, 1.0f) : 0.0f;
      }
    }
  }
}

std::vector<QueryVotes> Lift(const TrainingSet& set, ViewRenderer& renderer, const LiftOptions& options) {
  std::vector<QueryVotes> votes = ComputeLiftVotes(set, renderer);
  for (int round = 0; round < options.revote; ++round) {
    MaskWeights agreement = MaskAgreements(votes, set, renderer);
    for (std::vector<float>& a : agreement) {
      // Votes that agree with none of their masks (they select nothing) have
      // nothing to say about which mask to trust: every mask keeps weight 1.
      if (std::all_of(a.begin(), a.end(), [](float x) { return x <= 0; })) std::fill(a.begin(), a.end(), 1.0f);
    }
    votes = ComputeLiftVotes(set, renderer, &agreement);
  }
  if (options.pool_objects) PoolVotesByObject(set, &votes);
  if (options.fit_steps > 0) FitLiftLogits(set, renderer, options.fit_steps, options.fit_lr, &votes);
  return votes;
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
