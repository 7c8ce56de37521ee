#include "carf/refer/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "carf/core/error.h"

namespace carf::refer {

TrainerState InitialTrainerState(const FieldLayout& layout, uint64_t seed) {
  TrainerState s;
  InitialiseParams(layout, seed, &s.params);
  for (int g = 0; g < kNumLrGroups; ++g) {
    const size_t n = layout.params.GroupEnd(static_cast<LrGroup>(g)) - layout.params.GroupBegin(static_cast<LrGroup>(g));
    s.adam[static_cast<size_t>(g)].m.assign(n, 0.0f);
    s.adam[static_cast<size_t>(g)].v.assign(n, 0.0f);
  }
  s.rng.seed(seed);
  return s;
}

StepSampler::StepSampler(const TrainOptions& options, const TrainingSet& data) : options_(options), data_(&data) {
  options_.Check();
  for (size_t q = 0; q < data.queries.size(); ++q) {
    if (!data.queries[q].mask_views.empty()) trainable_.push_back(static_cast<int>(q));
    objects_.push_back(data.queries[q].object);
  }
  if (trainable_.empty()) ThrowInput("no query has a pseudo mask on a training view");
  if (options_.uses_votes() && data.votes.size() != data.queries.size()) {
    ThrowInput("--lambda-vote, --warm-start, --view-agreement and --pool-votes need the lifted votes of every query");
  }
  for (int q : trainable_) {
    if (!data.votes.empty() && !data.votes[static_cast<size_t>(q)].ids.empty()) voted_.push_back(q);
  }
  if (options_.warm_start_steps > 0 && voted_.empty()) ThrowInput("--warm-start: no query has lifted votes");
}

std::vector<int> StepSampler::SampleViews(const TrainQuery& q, fitting::Rng& rng) const {
  if (options_.views == 1 || q.pairs.empty()) {
    return {q.mask_views[fitting::UniformIndex(rng, q.mask_views.size())]};
  }
  const auto& pair = q.pairs[fitting::UniformIndex(rng, q.pairs.size())];
  std::vector<int> chosen = (rng() & 1) ? std::vector<int>{pair.first, pair.second}
                                        : std::vector<int>{pair.second, pair.first};
  while (static_cast<int>(chosen.size()) < options_.views) {
    std::vector<int> candidates;
    for (int v : chosen) {
      for (int p : data_->partners[static_cast<size_t>(v)]) {
        const bool masked = std::find(q.mask_views.begin(), q.mask_views.end(), p) != q.mask_views.end();
        const bool fresh = std::find(chosen.begin(), chosen.end(), p) == chosen.end() &&
                           std::find(candidates.begin(), candidates.end(), p) == candidates.end();
        if (masked && fresh) candidates.push_back(p);
      }
    }
    if (candidates.empty()) break;
    std::sort(candidates.begin(), candidates.end());
    chosen.push_back(candidates[fitting::UniformIndex(rng, candidates.size())]);
  }
  return chosen;
}

StepReport StepSampler::Sample(int64_t step, fitting::Rng& rng, StepProblem<float>* out) {
  StepReport report;
  report.step = step + 1;
  report.tau = options_.TauAt(step);
  // Distinct queries, drawn one after the other from those not yet drawn.
  report.warm = step < options_.warm_start_steps;
  std::vector<int> pool = report.warm ? voted_ : trainable_;
  const size_t count = std::min<size_t>(static_cast<size_t>(options_.queries_per_step), pool.size());
  for (size_t k = 0; k < count; ++k) {
    const size_t pick = fitting::UniformIndex(rng, pool.size());
    report.queries.push_back(pool[pick]);
    pool.erase(pool.begin() + static_cast<std::ptrdiff_t>(pick));
    report.views.push_back(SampleViews(data_->queries[static_cast<size_t>(report.queries.back())], rng));
  }

  StepProblem<float>& pb = *out;
  pb = StepProblem<float>();
  pb.positions = &data_->positions;
  for (const TrainQuery& k : data_->queries) pb.word_states.push_back(&k.words);
  for (const Mat<float>& c : data_->canonical) pb.canonical_states.push_back(&c);
  pb.objects = objects_;
  pb.tau = report.tau;
  pb.lambda_2view = options_.lambda_2view;
  pb.lambda_con = options_.lambda_con;
  // Warm start: the votes alone (no renders, no contrastive pooling).
  if (report.warm) {
    pb.lambda_2view = 1;
    pb.lambda_con = 0;
  }
  size_t total_views = 0;
  for (const auto& v : report.views) total_views += v.size();
  mask_buffers_.resize(total_views);
  size_t buffer = 0;
  for (size_t t = 0; t < report.queries.size(); ++t) {
    const TrainQuery& q = data_->queries[static_cast<size_t>(report.queries[t])];
    const std::vector<int>& views = report.views[t];
    QueryTerm<float> qt;
    qt.query = report.queries[t];
    const VoteTarget* voted = data_->votes.empty() ? nullptr : &data_->votes[static_cast<size_t>(qt.query)];
    if (options_.pool_votes && voted) qt.pool = std::max<size_t>(1, voted->selected);
    if ((report.warm || options_.lambda_vote > 0) && voted && !voted->ids.empty()) {
      const VoteTarget& target = *voted;
      ViewTerm<float> term;
      term.view = static_cast<int>(data_->views.size()) + qt.query;
      term.weight = report.warm ? 1.0 : options_.lambda_vote;
      term.mask = target.vote.data();
      term.pixel_weight = target.weight.data();
      term.camera = RowVec<float>::Zero(kCameraDescriptorSize);  // the mean training camera
      qt.views.push_back(std::move(term));
      if (report.warm) {
        pb.terms.push_back(std::move(qt));
        continue;
      }
    }
    for (size_t i = 0; i < views.size(); ++i) {
      const int v = views[i];
      const size_t slot = static_cast<size_t>(std::find(q.mask_views.begin(), q.mask_views.end(), v) - q.mask_views.begin());
      const std::vector<uint8_t>& mask = q.masks[slot];
      std::vector<float>& target = mask_buffers_[buffer++];
      target.resize(mask.size());
      for (size_t p = 0; p < mask.size(); ++p) target[p] = static_cast<float>(mask[p]) * (1.0f / 255.0f);
      ViewTerm<float> term;
      term.view = v;
      term.weight = views.size() == 1 ? 1.0
                    : i == 0          ? options_.pair_weight
                                      : (1.0 - options_.pair_weight) / static_cast<double>(views.size() - 1);
      if (options_.view_agreement && !q.agreement.empty()) term.weight *= q.agreement[slot];
      term.mask = target.data();
      term.camera = data_->views[static_cast<size_t>(v)].camera;
      qt.views.push_back(std::move(term));
    }
    pb.terms.push_back(std::move(qt));
  }
  return report;
}

void CheckStepFinite(const StepReport& report, const TrainingSet& data) {
  auto bad = [](double x) { return !std::isfinite(x); };
  if (bad(report.losses.total) || bad(report.grad_norm)) {
    const char* which = bad(report.losses.two_view) ? "L_2view" : bad(report.losses.contrastive) ? "L_con" : "gradient";
    ThrowError("step {}: the {} is not finite (L_2view {}, L_con {}, query {})", report.step, which,
               report.losses.two_view, report.losses.contrastive,
               data.queries[static_cast<size_t>(report.queries.front())].id);
  }
}

double MeanVoteBce(const StepProblem<float>& pb, const StepLosses& losses, size_t num_views) {
  double sum = 0;
  size_t terms = 0, index = 0;
  for (const QueryTerm<float>& t : pb.terms) {
    for (const ViewTerm<float>& v : t.views) {
      if (static_cast<size_t>(v.view) >= num_views && index < losses.bce.size()) {
        sum += losses.bce[index];
        ++terms;
      }
      ++index;
    }
  }
  return terms ? sum / static_cast<double>(terms) : 0.0;
}

void UpdateAverage(const TrainOptions& o, TrainerState* state) {
  if (o.ema_decay <= 0) return;
  if (state->average.size() != state->params.size()) {
    state->average.assign(state->params.begin(), state->params.end());
    return;
  }
  // Bias-free from the first step: the decay ramps as min(decay, (1 + t) / (10 + t)) (as TensorFlow's
  // ExponentialMovingAverage with num_updates), so early averages are not dominated by the initialisation.
  const double t = static_cast<double>(state->step);
  const float decay = static_cast<float>(std::min(o.ema_decay, (1.0 + t) / (10.0 + t)));
  for (size_t i = 0; i < state->params.size(); ++i) {
    state->average[i] = decay * state->average[i] + (1.0f - decay) * state->params[i];
  }
}

fitting::AdamOptions FieldAdamOptions() {
  fitting::AdamOptions adam;
  adam.epsilon = 1e-8;  // torch's default (the field's optimiser is torch.optim.Adam)
  return adam;
}

std::array<double, kNumLrGroups> LearningRates(const TrainOptions& o, int64_t step) {
  const double scale = o.LrScaleAt(step);
  return {o.features_lr() * scale, o.lr_field * scale, o.lr_text * scale, o.lr_camera * scale};
}

Trainer::Trainer(const FieldLayout& layout, const TrainOptions& options, const TrainingSet& data,
                 LogitRenderer<float>& renderer, int num_blocks)
    : layout_(&layout),
      options_(options),
      data_(&data),
      renderer_(&renderer),
      objective_(layout, num_blocks),
      sampler_(options, data) {
  grads_.assign(layout.params.total(), 0.0f);
}

StepReport Trainer::Step(TrainerState* state) {
  fitting::Rng rng = state->rng;  // committed only after a good step
  StepProblem<float> pb;
  StepReport report = sampler_.Sample(state->step, rng, &pb);

  const auto t0 = std::chrono::steady_clock::now();
  std::fill(grads_.begin(), grads_.end(), 0.0f);
  const auto t1 = std::chrono::steady_clock::now();
  report.losses = objective_.Evaluate(state->params.data(), pb, *renderer_, grads_.data());
  const auto t2 = std::chrono::steady_clock::now();
  double norm2 = 0;
  for (float g : grads_) norm2 += static_cast<double>(g) * g;
  report.grad_norm = std::sqrt(norm2);
  CheckStepFinite(report, *data_);
  report.vote = MeanVoteBce(pb, report.losses, data_->views.size());
  report.clipped = options_.clip_norm > 0 && report.grad_norm > options_.clip_norm;
  if (report.clipped) {
    const float s = static_cast<float>(options_.clip_norm / report.grad_norm);
    for (float& g : grads_) g *= s;
  }
  const fitting::AdamOptions adam = FieldAdamOptions();
  const std::array<double, kNumLrGroups> lrs = LearningRates(options_, report.step);
  layout_->params.ForEachGroup([&](size_t g, size_t begin, size_t end) {
    fitting::AdamUpdate(adam, lrs[g], grads_.data() + begin, end - begin, state->params.data() + begin, &state->adam[g]);
  });
  UpdateAverage(options_, state);
  report.losses.profile.optimiser += std::chrono::duration<double>(t1 - t0).count() +
                                     std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count();
  state->rng = rng;
  state->step = report.step;
  return report;
}

}  // namespace carf::refer
