// The step's work over the N Gaussians on the CPU (FieldObjective's hooks:
// the Gaussian branch, the interaction, renders and BCE through a
// LogitRenderer, the contrastive pooling) and inference: the logits of any
// text and camera (objective.h).
#include "carf/refer/objective.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"

namespace carf::refer {

namespace {

using Index = Eigen::Index;

template <typename T>
T SoftplusT(T x) {
  return x > T(0) ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}

template <typename T>
T Sigmoid(T x) {
  return x >= T(0) ? T(1) / (T(1) + std::exp(-x)) : std::exp(x) / (T(1) + std::exp(x));
}

}  // namespace

template <typename T>
FieldObjective<T>::FieldObjective(const FieldLayout& layout, int num_blocks) : FieldStep<T>(layout, num_blocks) {}

template <typename T>
std::vector<std::vector<T>> FieldObjective<T>::Logits(const T* params, const Mat<T>& positions,
                                                      const Mat<T>& word_states,
                                                      const std::vector<RowVec<T>>& cameras) {
  text_tapes_.resize(1);
  model_.SmallMlpForward(layout_->text_mlp, params, word_states, &text_tapes_[0]);
  E_ = text_tapes_[0].output();
  std::vector<RowVec<T>> cams = cameras;
  if (cams.empty()) cams.push_back(RowVec<T>::Zero(kCameraDescriptorSize));
  CameraForward(params, cams);
  model_.GaussiansForward(params, positions, &gaussians_);
  num_passes_ = 0;
  const TermPasses tp = AddQueryPasses(params, E_, 0, static_cast<int>(cams.size()));
  std::vector<InteractionTape<T>*> passes;
  for (size_t p = 0; p < num_passes_; ++p) passes.push_back(&tapes_[p]);
  model_.InteractionForward(params, gaussians_, passes, &stack_);
  ComputeOffsets(params, tp);
  logits_.resize(cams.size());
  for (int v = 0; v < tp.views; ++v) ViewLogits(tp, v, &logits_[static_cast<size_t>(v)]);
  return logits_;
}

template <typename T>
std::vector<std::vector<T>> FieldObjective<T>::LogitsOfTexts(const T* params, const Mat<T>& positions,
                                                             const std::vector<const Mat<T>*>& word_states,
                                                             const RowVec<T>& camera) {
  std::vector<std::vector<T>> out(word_states.size());
  if (word_states.empty()) return out;
  CameraForward(params, {camera});
  model_.GaussiansForward(params, positions, &gaussians_);
  text_tapes_.resize(kLogitsBatch);
  std::vector<TermPasses> batch;
  std::vector<InteractionTape<T>*> passes;
  for (size_t first = 0; first < word_states.size(); first += kLogitsBatch) {
    const size_t count = std::min(kLogitsBatch, word_states.size() - first);
    num_passes_ = 0;
    batch.clear();
    for (size_t k = 0; k < count; ++k) {
      model_.SmallMlpForward(layout_->text_mlp, params, *word_states[first + k], &text_tapes_[k]);
      batch.push_back(AddQueryPasses(params, text_tapes_[k].output(), 0, 1));  // every text on camera row 0
    }
    passes.clear();
    for (size_t p = 0; p < num_passes_; ++p) passes.push_back(&tapes_[p]);
    model_.InteractionForward(params, gaussians_, passes, &stack_);
    for (size_t k = 0; k < count; ++k) {
      ComputeOffsets(params, batch[k]);  // row 0's offset for this text, read at once
      ViewLogits(batch[k], 0, &out[first + k]);
    }
  }
  return out;
}

template <typename T>
Eigen::RowVectorXd FieldObjective<T>::Pool(const T* params, size_t pass, bool lerf, size_t k) {
  const Index n = static_cast<Index>(layout_->num_gaussians);
  const InteractionTape<T>& t0 = tapes_[pass];
  // Cosines of g against the units, projected in the forward's tile loop.
  scores_.resize(static_cast<size_t>(n));
  const ConstMatMap<T> dots = t0.proj.map();
  const BlockPartition& part = model_.partition();
  ForEachBlock(part, [&](int b) {
    for (size_t r = part.begin(b); r < part.end(b); ++r) {
      const Index i = static_cast<Index>(r);
      const double inv = 1.0 / std::max(static_cast<double>(t0.gnorm[i]), 1e-12);
      double worst = -1e300;
      for (Index c = 1; c < dots.cols(); ++c) worst = std::max(worst, static_cast<double>(dots(i, c)));
      scores_[r] = (static_cast<double>(dots(i, 0)) - (lerf ? worst : 0.0)) * inv;
    }
  });
  if (tops_.size() <= pass) tops_.resize(pass + 1);
  std::vector<size_t>& top = tops_[pass];
  top = TopIndices(scores_, k);
  model_.InteractionRows(params, gaussians_, stack_, t0, top, &top_rows_);
  Eigen::RowVectorXd fg = Eigen::RowVectorXd::Zero(layout_->config.dim);
  for (Index r = 0; r < top_rows_.rows(); ++r) fg += top_rows_.row(r).template cast<double>();
  return fg / static_cast<double>(top.size());
}

template <typename T>
void FieldObjective<T>::GaussiansForward(const T* params, const Mat<T>& positions) {
  model_.GaussiansForward(params, positions, &gaussians_);
}

template <typename T>
void FieldObjective<T>::InteractionForward(const T* params) {
  std::vector<InteractionTape<T>*> passes;
  for (size_t p = 0; p < num_passes_; ++p) passes.push_back(&tapes_[p]);
  model_.InteractionForward(params, gaussians_, passes, &stack_);
}

template <typename T>
void FieldObjective<T>::BeginBackward() {
  const Index n = static_cast<Index>(layout_->num_gaussians), d = layout_->config.dim;
  dG_.setZero(n, d);
  dP_.setZero(n, d);
  if (dm_.size() < num_passes_) dm_.resize(num_passes_);
  for (size_t p = 0; p < num_passes_; ++p) dm_[p].setZero(n);
}

template <typename T>
double FieldObjective<T>::ViewBce(int pass, T offset, const ViewTerm<T>& vt, double weight, bool grads,
                                  double* dlogit_sum) {
  const Index n = static_cast<Index>(layout_->num_gaussians);
  logits_.resize(1);
  logits_[0].resize(static_cast<size_t>(n));
  Eigen::Map<ColVec<T>>(logits_[0].data(), n) = tapes_[static_cast<size_t>(pass)].base.array() + offset;
  renderer_->Render(vt.view, logits_[0].data(), &image_);
  const size_t pixels = image_.size();
  CARF_ASSERT(pixels == renderer_->Pixels(vt.view) && pixels > 0);
  double bce = 0;
  dimage_.resize(pixels);
  const T scale = static_cast<T>(weight / static_cast<double>(pixels));
  for (size_t p = 0; p < pixels; ++p) {
    const T m = image_[p], y = vt.mask[p], w = vt.pixel_weight ? vt.pixel_weight[p] : T(1);
    bce += static_cast<double>(w * (SoftplusT(m) - y * m));
    dimage_[p] = w * (Sigmoid(m) - y) * scale;
  }
  if (!grads) return bce / static_cast<double>(pixels);
  renderer_->Backward(vt.view, dimage_.data(), &dlogits_);
  // dlogits_ is a plain vector: summed in index order (an Eigen reduction over
  // a mapped, arbitrarily aligned array would round by its address).
  ColVec<T>& dm = dm_[static_cast<size_t>(pass)];
  double sum = 0;
  for (Index i = 0; i < n; ++i) {
    dm[i] += dlogits_[static_cast<size_t>(i)];
    sum += dlogits_[static_cast<size_t>(i)];
  }
  *dlogit_sum = sum;
  return bce / static_cast<double>(pixels);
}

template <typename T>
void FieldObjective<T>::InteractionBackward(const T* params, T* grads) {
  pass_grads_.resize(num_passes_);
  for (size_t p = 0; p < num_passes_; ++p) {
    InteractionGrad<T>& pg = pass_grads_[p];
    pg.tape = &tapes_[p];
    pg.dm = &dm_[p];
    pg.dE = &dE_pass_[p];
    pg.share = shares_[p];
    pg.extra.clear();
    if (shares_[p].size() > 0) pg.extra = tops_[p];
  }
  model_.InteractionBackward(params, gaussians_, stack_, pass_grads_, &dG_, &dP_, grads);
  for (size_t p = 0; p < num_passes_; ++p) debar_pass_[p] = pass_grads_[p].debar;
}

template <typename T>
void FieldObjective<T>::GaussiansBackward(const T* params, const Mat<T>& positions, T* grads) {
  model_.GaussiansBackward(params, positions, gaussians_, dG_, dP_, grads);
}

template <typename T>
StepLosses FieldObjective<T>::Evaluate(const T* params, const StepProblem<T>& pb, LogitRenderer<T>& renderer,
                                       T* grads) {
  renderer_ = &renderer;
  return Run(params, pb, grads);
}

template class FieldObjective<float>;
template class FieldObjective<double>;

}  // namespace carf::refer
