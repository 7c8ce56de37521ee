// The orchestration of a step shared by both backends (objective.h,
// FieldStep): the text and camera branches, the passes' words and camera
// offsets, the contrastive loss over the pooled features, and Run, which
// sequences the phases and the backend's hooks; and the per-module profile.
#include "carf/refer/objective.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "carf/core/error.h"

namespace carf::refer {

namespace {

using Index = Eigen::Index;

// log(1 + exp(x)) without overflow.
double Softplus(double x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }

// Cosine of two rows and its gradients (scaled by `upstream`) added to da, db.
template <typename A, typename B>
double Cosine(const A& a, const B& b) {
  const double na = std::max(a.norm(), 1e-12), nb = std::max(b.norm(), 1e-12);
  return a.dot(b) / (na * nb);
}
template <typename A, typename B, typename DA, typename DB>
void CosineBackward(const A& a, const B& b, double upstream, DA* da, DB* db) {
  const double na = std::max(a.norm(), 1e-12), nb = std::max(b.norm(), 1e-12);
  const double c = a.dot(b) / (na * nb);
  if (da) *da += upstream * (b / (na * nb) - c * a / (na * na));
  if (db) *db += upstream * (a / (na * nb) - c * b / (nb * nb));
}

}  // namespace

void StepProfile::Add(const StepProfile& o) {
  text += o.text;
  camera += o.camera;
  gaussians_forward += o.gaussians_forward;
  interaction_forward += o.interaction_forward;
  render += o.render;
  contrastive += o.contrastive;
  interaction_backward += o.interaction_backward;
  gaussians_backward += o.gaussians_backward;
  optimiser += o.optimiser;
}

double StepProfile::total() const {
  return text + camera + gaussians_forward + interaction_forward + render + contrastive + interaction_backward +
         gaussians_backward + optimiser;
}

namespace {

// Adds the seconds since the last call to *slot.
class Stopwatch {
 public:
  void Lap(double* slot) {
    const auto now = std::chrono::steady_clock::now();
    *slot += std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

}  // namespace

std::vector<size_t> TopIndices(const std::vector<double>& scores, size_t k) {
  k = std::min(k, scores.size());
  std::vector<size_t> idx(scores.size());
  std::iota(idx.begin(), idx.end(), size_t{0});
  auto better = [&](size_t a, size_t b) { return scores[a] > scores[b] || (scores[a] == scores[b] && a < b); };
  std::nth_element(idx.begin(), idx.begin() + static_cast<std::ptrdiff_t>(k), idx.end(), better);
  idx.resize(k);
  std::sort(idx.begin(), idx.end());
  return idx;
}

template <typename T>
FieldStep<T>::FieldStep(const FieldLayout& layout, int num_blocks) : layout_(&layout), model_(layout, num_blocks) {}

template <typename T>
void FieldStep<T>::CameraForward(const T* params, const std::vector<RowVec<T>>& cameras) {
  if (!layout_->config.uses_camera()) return;
  camera_in_.resize(static_cast<Index>(cameras.size()), kCameraDescriptorSize);
  for (size_t v = 0; v < cameras.size(); ++v) camera_in_.row(static_cast<Index>(v)) = cameras[v];
  model_.SmallMlpForward(layout_->camera_mlp, params, camera_in_, &camera_tape_);
}

template <typename T>
T FieldStep<T>::TextDirectionShare(const T* params, Eigen::Index words) const {
  const FieldConfig& c = layout_->config;
  const T scale = c.logit_scale ? std::exp(params[layout_->logit_scale]) : T(1);
  return c.text_mean ? scale / static_cast<T>(words) : scale;
}

template <typename T>
typename FieldStep<T>::TermPasses FieldStep<T>::AddQueryPasses(const T* params, const Mat<T>& E, int row0,
                                                                         int views) {
  const bool lang = layout_->config.cam_fusion == CamFusion::kLang;
  TermPasses tp;
  tp.first = static_cast<int>(num_passes_);
  tp.count = lang ? views : 1;
  tp.row0 = row0;
  tp.views = views;
  num_passes_ += static_cast<size_t>(tp.count);
  if (tapes_.size() < num_passes_) tapes_.resize(num_passes_);
  for (int p = 0; p < tp.count; ++p) {
    InteractionTape<T>& t = tapes_[static_cast<size_t>(tp.first + p)];
    t.E = E;
    if (lang) t.E.rowwise() += camera_tape_.output().row(row0 + p);
    t.ebar = t.E.colwise().sum() * TextDirectionShare(params, t.E.rows());
    t.units.resize(layout_->config.dim, 0);
  }
  return tp;
}

template <typename T>
void FieldStep<T>::ComputeOffsets(const T* params, const TermPasses& tp) {
  const FieldLayout& l = *layout_;
  const Index d = l.config.dim;
  const size_t rows = static_cast<size_t>(tp.row0 + tp.views);
  if (offsets_.size() < rows) offsets_.resize(rows);
  for (int v = 0; v < tp.views; ++v) {
    T& off = offsets_[static_cast<size_t>(tp.row0 + v)];
    off = T(0);
    if (l.config.cam_fusion == CamFusion::kMlp) {
      off = camera_tape_.output().row(tp.row0 + v).dot(tapes_[static_cast<size_t>(tp.first)].ebar);
    } else if (l.config.cam_fusion == CamFusion::kPost) {
      off = camera_tape_.output().row(tp.row0 + v).dot(ConstRowVecMap<T>(params + l.post.w, d)) + params[l.post.b];
    }
  }
}

template <typename T>
void FieldStep<T>::ViewLogits(const TermPasses& tp, int v, std::vector<T>* logits) const {
  const InteractionTape<T>& t = tapes_[static_cast<size_t>(tp.pass_of_view(v))];
  const Index n = static_cast<Index>(layout_->num_gaussians);
  logits->resize(static_cast<size_t>(n));
  Eigen::Map<ColVec<T>> m(logits->data(), n);
  m = t.base.array() + offsets_[static_cast<size_t>(tp.row0 + v)];
}

template <typename T>
Mat<T> FieldStep<T>::PoolingUnits(int query, size_t nqueries) const {
  const Index d = layout_->config.dim;
  const size_t ncanon = et_.size() - nqueries;  // et_: the queries, then the canonical phrases
  // Column 0 the query, the others the canonical phrases (LERF relevancy
  // min_k exp(cq) / (exp(cq) + exp(ck)) = sigmoid(cq - max_k ck), so Gaussians rank by cq - max ck).
  Mat<T> units(d, static_cast<Index>(1 + ncanon));
  const Eigen::RowVectorXd& eq = et_[static_cast<size_t>(query)];
  units.col(0) = (eq / std::max(eq.norm(), 1e-12)).transpose().template cast<T>();
  for (size_t c = 0; c < ncanon; ++c) {
    const Eigen::RowVectorXd& ec = et_[nqueries + c];
    units.col(static_cast<Index>(1 + c)) = (ec / std::max(ec.norm(), 1e-12)).transpose().template cast<T>();
  }
  return units;
}

template <typename T>
double FieldStep<T>::Contrastive(const StepProblem<T>& pb, int query, const Eigen::RowVectorXd& fg,
                                      bool want_grads, Eigen::RowVectorXd* dfg,
                                      std::vector<Eigen::RowVectorXd>* det) const {
  const Index d = layout_->config.dim;
  const size_t nq = pb.word_states.size();
  const double temp = layout_->config.contrastive_temperature;
  std::vector<double> s(nq);
  for (size_t q = 0; q < nq; ++q) s[q] = Cosine(fg, et_[q]) / temp;
  const int obj = pb.objects[static_cast<size_t>(query)];
  double amax = -1e300;
  for (size_t p = 0; p < nq; ++p) {
    if (pb.objects[p] != obj) continue;
    for (size_t q = 0; q < nq; ++q) {
      if (pb.objects[q] != obj) amax = std::max(amax, s[q] - s[p]);
    }
  }
  double sum = 0;
  for (size_t p = 0; p < nq; ++p) {
    if (pb.objects[p] != obj) continue;
    for (size_t q = 0; q < nq; ++q) {
      if (pb.objects[q] != obj) sum += std::exp(s[q] - s[p] - amax);
    }
  }
  const double loss = Softplus(amax + std::log(sum));
  if (!want_grads) return loss;
  // dL/d(s_n - s_p) = exp(s_n - s_p) / (1 + Z) = exp(s_n - s_p - L).
  std::vector<double> ds(nq, 0.0);
  for (size_t p = 0; p < nq; ++p) {
    if (pb.objects[p] != obj) continue;
    for (size_t q = 0; q < nq; ++q) {
      if (pb.objects[q] == obj) continue;
      const double w = std::exp(s[q] - s[p] - loss);
      ds[q] += w;
      ds[p] -= w;
    }
  }
  *dfg = Eigen::RowVectorXd::Zero(d);
  det->assign(nq, Eigen::RowVectorXd::Zero(d));
  for (size_t q = 0; q < nq; ++q) CosineBackward(fg, et_[q], ds[q] / temp, dfg, &(*det)[q]);
  return loss;
}

template <typename T>
StepLosses FieldStep<T>::Run(const T* params, const StepProblem<T>& pb, T* grads) {
  const FieldLayout& l = *layout_;
  const CamFusion fusion = l.config.cam_fusion;
  const Index d = l.config.dim;
  const Index n = static_cast<Index>(l.num_gaussians);
  const size_t nq = pb.word_states.size();
  const size_t num_terms = pb.terms.size();
  CARF_ASSERT(num_terms > 0 && pb.objects.size() == nq);
  // The contrastive loss needs a negative: a query of another object.
  auto has_negative = [&](int q) {
    return std::any_of(pb.objects.begin(), pb.objects.end(), [&](int o) { return o != pb.objects[static_cast<size_t>(q)]; });
  };
  bool any_contrastive = false;
  for (const QueryTerm<T>& t : pb.terms) {
    CARF_ASSERT(t.query >= 0 && static_cast<size_t>(t.query) < nq && !t.views.empty());
    any_contrastive |= pb.lambda_con > 0 && has_negative(t.query);
  }
  const bool lerf = any_contrastive && l.config.selection == Selection::kLerf;
  const double term_scale = 1.0 / static_cast<double>(num_terms);
  StepLosses losses;
  StepProfile& prof = losses.profile;
  Stopwatch clock;

  // Text branch: the terms' queries; every query for the contrastive loss,
  // and the canonical phrases for LERF-style selection.
  const size_t ncanon = lerf ? pb.canonical_states.size() : 0;
  std::vector<bool> needed(nq + ncanon, any_contrastive);
  for (size_t c = nq; c < nq + ncanon; ++c) needed[c] = true;
  for (const QueryTerm<T>& t : pb.terms) needed[static_cast<size_t>(t.query)] = true;
  text_tapes_.resize(nq + ncanon);
  et_.assign(nq + ncanon, Eigen::RowVectorXd());
  for (size_t k = 0; k < nq + ncanon; ++k) {
    if (!needed[k]) continue;
    const Mat<T>& states = k < nq ? *pb.word_states[k] : *pb.canonical_states[k - nq];
    model_.SmallMlpForward(l.text_mlp, params, states, &text_tapes_[k]);
    et_[k] = text_tapes_[k].output().colwise().mean().template cast<double>();
  }
  dE_text_.resize(nq);
  for (size_t k = 0; k < nq; ++k) {
    if (needed[k]) dE_text_[k].setZero(pb.word_states[k]->rows(), d);
  }
  clock.Lap(&prof.text);
  std::vector<RowVec<T>> cameras;
  for (const QueryTerm<T>& t : pb.terms) {
    for (const ViewTerm<T>& v : t.views) cameras.push_back(v.camera);
  }
  CameraForward(params, cameras);
  clock.Lap(&prof.camera);
  GaussiansForward(params, *pb.positions);
  clock.Lap(&prof.gaussians_forward);

  // Every pass of the step in one batched forward.
  std::vector<TermPasses> term_passes(num_terms);
  std::vector<bool> contrastive(num_terms);
  num_passes_ = 0;
  int row0 = 0;
  for (size_t k = 0; k < num_terms; ++k) {
    const QueryTerm<T>& term = pb.terms[k];
    term_passes[k] = AddQueryPasses(params, text_tapes_[static_cast<size_t>(term.query)].output(), row0,
                                    static_cast<int>(term.views.size()));
    contrastive[k] = pb.lambda_con > 0 && has_negative(term.query);
    if (contrastive[k]) tapes_[static_cast<size_t>(term_passes[k].first)].units = PoolingUnits(term.query, nq);
    row0 += static_cast<int>(term.views.size());
  }
  InteractionForward(params);
  for (const TermPasses& tp : term_passes) ComputeOffsets(params, tp);
  clock.Lap(&prof.interaction_forward);

  // Renders and BCE-with-logits against the soft masks; the logits'
  // gradients summed per pass, with the camera's share of them.
  if (grads) {
    BeginBackward();
    if (l.config.uses_camera()) dfcam_.setZero(static_cast<Index>(cameras.size()), d);
  }
  std::vector<RowVec<T>> debar_cam(num_passes_, RowVec<T>::Zero(d));
  for (size_t k = 0; k < num_terms; ++k) {
    const QueryTerm<T>& term = pb.terms[k];
    const TermPasses& tp = term_passes[k];
    double two_view = 0;
    for (int v = 0; v < tp.views; ++v) {
      const ViewTerm<T>& vt = term.views[static_cast<size_t>(v)];
      const size_t pass = static_cast<size_t>(tp.pass_of_view(v));
      const Index row = tp.row0 + v;
      double sum = 0;
      const double bce = ViewBce(static_cast<int>(pass), offsets_[static_cast<size_t>(row)], vt,
                                 pb.lambda_2view * vt.weight * term_scale, grads != nullptr, &sum);
      losses.bce.push_back(bce);
      two_view += vt.weight * bce;
      if (!grads) continue;
      const T total = static_cast<T>(sum);
      if (fusion == CamFusion::kMlp) {
        debar_cam[pass] += total * camera_tape_.output().row(row);
        dfcam_.row(row) += total * tapes_[pass].ebar;
      } else if (fusion == CamFusion::kPost) {
        RowVecMap<T>(grads + l.post.w, d) += total * camera_tape_.output().row(row);
        grads[l.post.b] += total;
        dfcam_.row(row) += total * ConstRowVecMap<T>(params + l.post.w, d);
      }
    }
    losses.two_view += term_scale * two_view;
  }
  clock.Lap(&prof.render);

  // Contrastive loss of each term, pooled over the top-tau Gaussians of its first pass.
  const double con_scale = pb.lambda_con * term_scale;
  shares_.assign(num_passes_, RowVec<T>());
  std::vector<std::vector<Eigen::RowVectorXd>> dets(num_terms);
  for (size_t k = 0; k < num_terms; ++k) {
    if (!contrastive[k]) continue;
    const size_t k_top =
        pb.terms[k].pool > 0
            ? std::min<size_t>(static_cast<size_t>(n), pb.terms[k].pool)
            : std::min<size_t>(static_cast<size_t>(n),
                               std::max<size_t>(1, static_cast<size_t>(std::ceil(pb.tau * static_cast<double>(n)))));
    const size_t first = static_cast<size_t>(term_passes[k].first);
    const Eigen::RowVectorXd fg = Pool(params, first, lerf, k_top);
    Eigen::RowVectorXd dfg;
    losses.contrastive += term_scale * Contrastive(pb, pb.terms[k].query, fg, grads != nullptr, &dfg, &dets[k]);
    losses.pooled = k_top;
    if (grads) shares_[first] = (dfg * (con_scale / static_cast<double>(k_top))).template cast<T>();
  }
  clock.Lap(&prof.contrastive);
  losses.total = pb.lambda_2view * losses.two_view + pb.lambda_con * losses.contrastive;
  if (!grads) return losses;

  // Backward of every pass at once: g -> dG, dP and the words; through
  // base = g ebar and the camera's offset, the word sums.
  if (dE_pass_.size() < num_passes_) dE_pass_.resize(num_passes_);
  debar_pass_.assign(num_passes_, RowVec<T>::Zero(d));
  for (size_t p = 0; p < num_passes_; ++p) dE_pass_[p].setZero(tapes_[p].E.rows(), d);
  InteractionBackward(params, grads);
  for (size_t k = 0; k < num_terms; ++k) {
    const TermPasses& tp = term_passes[k];
    Mat<T>& dEq = dE_text_[static_cast<size_t>(pb.terms[k].query)];
    for (int p = 0; p < tp.count; ++p) {
      const size_t pass = static_cast<size_t>(tp.first + p);
      Mat<T>& dE = dE_pass_[pass];
      // ebar = scale * sum_l E_l (or their mean): every word's share of dL/debar,
      // and the scale's gradient dL/debar . ebar (d ebar / d log scale = ebar).
      const RowVec<T> debar = debar_cam[pass] + debar_pass_[pass];
      dE.rowwise() += TextDirectionShare(params, dE.rows()) * debar;
      if (l.config.logit_scale) grads[l.logit_scale] += debar.dot(tapes_[pass].ebar);
      if (fusion == CamFusion::kLang) dfcam_.row(tp.row0 + p) += dE.colwise().sum();
      dEq += dE;
    }
    if (contrastive[k]) {
      for (size_t q = 0; q < nq; ++q) {
        const Index rows = dE_text_[q].rows();
        dE_text_[q].rowwise() += (dets[k][q] * (con_scale / static_cast<double>(rows))).template cast<T>();
      }
    }
  }
  clock.Lap(&prof.interaction_backward);

  GaussiansBackward(params, *pb.positions, grads);
  clock.Lap(&prof.gaussians_backward);
  for (size_t k = 0; k < nq; ++k) {
    if (!needed[k]) continue;
    model_.SmallMlpBackward(l.text_mlp, params, *pb.word_states[k], text_tapes_[k], dE_text_[k], grads, nullptr);
  }
  clock.Lap(&prof.text);
  if (l.config.uses_camera()) {
    model_.SmallMlpBackward(l.camera_mlp, params, camera_in_, camera_tape_, dfcam_, grads, nullptr);
  }
  clock.Lap(&prof.camera);
  return losses;
}

template class FieldStep<float>;
template class FieldStep<double>;

}  // namespace carf::refer
