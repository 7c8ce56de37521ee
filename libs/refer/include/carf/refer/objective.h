// One training step's loss and gradient (design notes §6): the field's
// logits for the step's query in each GCLA view, their renders, BCE against
// the pseudo masks, and the contrastive loss over all queries:
//
//   L = lambda_2view * sum_v w_v BCE(render_v(m^(v)), y_v) + lambda_con * L_con
//
// Rendering is behind LogitRenderer: the trainer composites with captured
// weights or the rasterizer; the tests use a dense matrix in double precision.
// FieldStep orchestrates a step for both backends; FieldObjective is the CPU's.
#pragma once

#include <cstddef>
#include <vector>

#include "carf/refer/field_model.h"

namespace carf::refer {

// Renders per-Gaussian logits (N) of one view into an image (pixels) and
// back: a linear map, so Backward is its transpose.
template <typename T>
class LogitRenderer {
 public:
  virtual ~LogitRenderer() = default;
  virtual size_t Pixels(int view) const = 0;
  virtual void Render(int view, const T* logits, std::vector<T>* image) = 0;
  virtual void Backward(int view, const T* dimage, std::vector<T>* dlogits) = 0;
};

template <typename T>
struct ViewTerm {
  int view = 0;         // the renderer's view id
  double weight = 1.0;  // alpha for the anchor, the rest share 1 - alpha
  const T* mask = nullptr;  // Pixels(view) soft targets in [0, 1]
  // Pixels(view) non-negative weights of the pixels' BCE, mean 1 (nullptr:
  // all 1). The vote terms (lift.h) weight each Gaussian by its support.
  const T* pixel_weight = nullptr;
  RowVec<T> camera;     // standardised descriptor (kCameraDescriptorSize), unused with --no-cam
};

// One query of a step with its GCLA views.
template <typename T>
struct QueryTerm {
  int query = 0;
  size_t pool = 0;  // Gaussians the contrastive loss pools (0: the problem's tau of all)
  std::vector<ViewTerm<T>> views;
};

// A step: one or more query terms over the same Gaussians; the loss is the
// mean of the terms' losses (so one term is exactly the paper's step).
template <typename T>
struct StepProblem {
  const Mat<T>* positions = nullptr;      // N x 3, normalised
  std::vector<const Mat<T>*> word_states; // per query: L_k x H (no [CLS]/[SEP], no padding)
  std::vector<int> objects;               // per query: object index (positives share it)
  std::vector<QueryTerm<T>> terms;
  std::vector<const Mat<T>*> canonical_states;  // --selection lerf: "object", "things", ...
  double tau = 0.1;                       // top fraction pooled by the contrastive loss
  double lambda_2view = 1.0, lambda_con = 1.0;
};

// Seconds of one step per module (a measurement, for the benchmark table).
struct StepProfile {
  double text = 0, camera = 0, gaussians_forward = 0, interaction_forward = 0, render = 0, contrastive = 0,
         interaction_backward = 0, gaussians_backward = 0, optimiser = 0;
  void Add(const StepProfile& o);
  double total() const;
};

struct StepLosses {
  double total = 0, two_view = 0, contrastive = 0;  // means over the terms
  std::vector<double> bce;  // per view, the terms' views in order
  size_t pooled = 0;        // Gaussians in each contrastive pooling
  StepProfile profile;
};

// The orchestration of one step, shared by both backends: the CPU's
// FieldObjective (below) and the CUDA backend's DeviceFieldObjective
// (carf/refer/device_objective.h). Run does what is word- or view-sized - the
// text and camera branches, the keys' algebra, the camera offsets, the
// contrastive loss over the pooled features - and hands the work over the N
// Gaussians to the hooks each backend implements. Each backend has its own
// Evaluate, taking its own kind of renderer.
template <typename T>
class FieldStep {
 public:
  virtual ~FieldStep() = default;

 protected:
  FieldStep(const FieldLayout& layout, int num_blocks);

  // A step on `params` (host values of everything but, on the device, the
  // per-Gaussian features) adding into host `grads` (nullptr: forward only).
  StepLosses Run(const T* params, const StepProblem<T>& problem, T* grads);

  // The hooks. Passes are tapes_[0, num_passes_), their E, ebar and units set.
  virtual void GaussiansForward(const T* params, const Mat<T>& positions) = 0;
  virtual void InteractionForward(const T* params) = 0;
  // Zeroes the backward's per-Gaussian accumulators.
  virtual void BeginBackward() = 0;
  // BCE of pass `pass`'s logits (+ offset) rendered in view vt.view against
  // vt.mask; with grads, dL/dlogits (dL/dimage = (sigmoid - y) weight /
  // pixels) is added to the pass's dL/dbase and its sum written to *dlogit_sum.
  virtual double ViewBce(int pass, T offset, const ViewTerm<T>& view, double weight, bool grads,
                         double* dlogit_sum) = 0;
  // The mean of g over the k Gaussians of pass `pass` that rank highest for
  // `units` (column 0 the query; with lerf minus the best of the others),
  // remembered as the pass's pooled rows for the backward.
  virtual Eigen::RowVectorXd Pool(const T* params, size_t pass, bool lerf, size_t k) = 0;
  // From each pass's dL/dbase and pooled share (shares_): adds into grads and
  // fills dE_pass_ (zeroed by the caller) and debar_pass_.
  virtual void InteractionBackward(const T* params, T* grads) = 0;
  virtual void GaussiansBackward(const T* params, const Mat<T>& positions, T* grads) = 0;

  // The interaction passes of one query term: one, or one per view with
  // --cam-fusion lang; its views are camera rows [row0, row0 + views).
  struct TermPasses {
    int first = 0, count = 1, row0 = 0, views = 0;
    int pass_of_view(int v) const { return count == 1 ? first : first + v; }
  };
  void CameraForward(const T* params, const std::vector<RowVec<T>>& cameras);
  // Appends the passes of one query with words E to tapes_.
  TermPasses AddQueryPasses(const T* params, const Mat<T>& E, int row0, int views);
  // dL/dE_l of every word from dL/debar (ebar = scale * the words' sum or mean).
  T TextDirectionShare(const T* params, Eigen::Index words) const;
  // offsets_ of the term's camera rows (mlp, post), after the forward.
  void ComputeOffsets(const T* params, const TermPasses& tp);
  void ViewLogits(const TermPasses& tp, int v, std::vector<T>* logits) const;
  // d x (1 + canonical) unit text directions that rank Gaussians for `query`'s
  // pooling (et_ holds the nqueries queries, then the canonical phrases).
  Mat<T> PoolingUnits(int query, size_t nqueries) const;
  // The contrastive loss of `query` for the pooled feature fg; with
  // want_grads, dfg and det (per query) filled.
  double Contrastive(const StepProblem<T>& pb, int query, const Eigen::RowVectorXd& fg, bool want_grads,
                     Eigen::RowVectorXd* dfg, std::vector<Eigen::RowVectorXd>* det) const;

  const FieldLayout* layout_;
  FieldModel<T> model_;  // the word- and camera-sized MLPs run here on the host for both backends
  MlpTape<T> camera_tape_;
  Mat<T> camera_in_;
  std::vector<MlpTape<T>> text_tapes_;
  std::vector<Mat<T>> dE_text_;  // per query: dL/dE (L_k x d)
  Mat<T> dfcam_;
  std::vector<Eigen::RowVectorXd> et_;  // mean word embedding per query (+ canonical)
  // The step's passes: tapes_[0, num_passes_) (the vector only grows, so their buffers are reused).
  std::vector<InteractionTape<T>> tapes_;
  size_t num_passes_ = 0;
  InteractionStack<T> stack_;
  std::vector<T> offsets_;  // per camera row: the camera's scalar logit offset (mlp, post)
  // Backward, per pass: the pooled rows' share of dL/dg (empty: none), dL/dE and dL/debar.
  std::vector<RowVec<T>> shares_;
  std::vector<Mat<T>> dE_pass_;
  std::vector<RowVec<T>> debar_pass_;
};

// The step on the CPU, with a LogitRenderer, and inference (the field's
// logits for any text and camera); blocked over Gaussians (num_blocks <= 0:
// one block per pool thread).
template <typename T>
class FieldObjective : public FieldStep<T> {
 public:
  FieldObjective(const FieldLayout& layout, int num_blocks = 0);

  // Forward, and with grads != nullptr (a zeroed, full-size vector) the backward too.
  StepLosses Evaluate(const T* params, const StepProblem<T>& problem, LogitRenderer<T>& renderer, T* grads);

  // Per-Gaussian logits of one text (L x H word states) for each camera
  // (standardised descriptors; ignored with --no-cam): inference.
  std::vector<std::vector<T>> Logits(const T* params, const Mat<T>& positions, const Mat<T>& word_states,
                                     const std::vector<RowVec<T>>& cameras);

  // Per-Gaussian logits of several texts (each L_k x H word states) under one
  // camera: the Gaussian branch runs once and the texts' interactions are
  // stacked as a training step's queries are (kLogitsBatch at a time, so the
  // stack's memory stays a step's). Each text's logits are Logits' for it.
  static constexpr size_t kLogitsBatch = 8;
  std::vector<std::vector<T>> LogitsOfTexts(const T* params, const Mat<T>& positions,
                                            const std::vector<const Mat<T>*>& word_states, const RowVec<T>& camera);

 protected:
  void GaussiansForward(const T* params, const Mat<T>& positions) override;
  void InteractionForward(const T* params) override;
  void BeginBackward() override;
  double ViewBce(int pass, T offset, const ViewTerm<T>& view, double weight, bool grads, double* dlogit_sum) override;
  Eigen::RowVectorXd Pool(const T* params, size_t pass, bool lerf, size_t k) override;
  void InteractionBackward(const T* params, T* grads) override;
  void GaussiansBackward(const T* params, const Mat<T>& positions, T* grads) override;

 private:
  using Base = FieldStep<T>;
  using typename Base::TermPasses;
  using Base::layout_, Base::model_, Base::text_tapes_, Base::tapes_, Base::num_passes_, Base::stack_,
      Base::offsets_, Base::shares_, Base::dE_pass_, Base::debar_pass_;
  using Base::Run, Base::CameraForward, Base::AddQueryPasses, Base::ComputeOffsets, Base::ViewLogits;

  LogitRenderer<T>* renderer_ = nullptr;
  GaussianTape<T> gaussians_;
  Mat<T> E_;  // Logits: the text's words
  Mat<T> dG_, dP_;
  std::vector<ColVec<T>> dm_;
  std::vector<InteractionGrad<T>> pass_grads_;
  std::vector<std::vector<size_t>> tops_;
  Mat<T> top_rows_;
  std::vector<double> scores_;
  std::vector<std::vector<T>> logits_;
  std::vector<T> dlogits_;
  std::vector<T> image_, dimage_;
};

// Indices of the k largest scores (ties: the lower index), ascending.
std::vector<size_t> TopIndices(const std::vector<double>& scores, size_t k);

}  // namespace carf::refer
