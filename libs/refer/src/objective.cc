#include "carf/refer/objective.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "carf/core/error.h"

namespace carf::refer {

namespace {

using Index = Eigen::Index;

// log(1 + exp(x)) without overflow.
double Softplus(double x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }

template <typename T>
T SoftplusT(T x) {
  return x > T(0) ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}

template <typename T>
T Sigmoid(T x) {
  return x >= T(0) ? T(1) / (T(1) + std::exp(-x)) : std::exp(x) / (T(1) + std::exp(x));
}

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
FieldObjective<T>::FieldObjective(const FieldLayout& layout, int num_blocks)
    : layout_(&layout), model_(layout, num_blocks) {}

template <typename T>
void FieldObjective<T>::Forward(const T* params, const Mat<T>& positions, const Mat<T>& E, int num_views,
                                const std::vector<RowVec<T>>& cameras) {
  const FieldLayout& l = *layout_;
  const CamFusion fusion = l.config.cam_fusion;
  const Index d = l.config.dim;
  // Camera embeddings of the step's views (one MLP call over all of them).
  const Mat<T>* fcam = nullptr;
  if (l.config.uses_camera()) {
    camera_in_.resize(num_views, kCameraDescriptorSize);
    for (int v = 0; v < num_views; ++v) camera_in_.row(v) = cameras[static_cast<size_t>(v)];
    model_.SmallMlpForward(l.camera_mlp, params, camera_in_, &camera_tape_);
    fcam = &camera_tape_.output();
  }
  model_.GaussiansForward(params, positions, &gaussians_);
  const int num_passes = fusion == CamFusion::kLang ? num_views : 1;
  passes_.resize(static_cast<size_t>(num_passes));
  for (int p = 0; p < num_passes; ++p) {
    Pass& pass = passes_[static_cast<size_t>(p)];
    if (fusion == CamFusion::kLang) {
      Mat<T> words = E;
      words.rowwise() += fcam->row(p);
      model_.InteractionForward(params, gaussians_, words, &pass.tape);
    } else {
      model_.InteractionForward(params, gaussians_, E, &pass.tape);
    }
    pass.ebar = pass.tape.E.colwise().sum();
  }
  offsets_.assign(static_cast<size_t>(num_views), T(0));
  for (int v = 0; v < num_views; ++v) {
    if (fusion == CamFusion::kMlp) {
      offsets_[static_cast<size_t>(v)] = fcam->row(v).dot(passes_[0].ebar);
    } else if (fusion == CamFusion::kPost) {
      offsets_[static_cast<size_t>(v)] = fcam->row(v).dot(ConstRowVecMap<T>(params + l.post.w, d)) + params[l.post.b];
    }
  }
  logits_.resize(static_cast<size_t>(num_views));
  for (int v = 0; v < num_views; ++v) ViewLogits(v, &logits_[static_cast<size_t>(v)]);
}

template <typename T>
void FieldObjective<T>::ViewLogits(int v, std::vector<T>* logits) const {
  const Pass& pass = passes_[passes_.size() == 1 ? 0 : static_cast<size_t>(v)];
  const Index n = static_cast<Index>(layout_->num_gaussians);
  logits->resize(static_cast<size_t>(n));
  Eigen::Map<ColVec<T>> m(logits->data(), n);
  m.noalias() = pass.tape.g * pass.ebar.transpose();
  m.array() += offsets_[static_cast<size_t>(v)];
}

template <typename T>
std::vector<std::vector<T>> FieldObjective<T>::Logits(const T* params, const Mat<T>& positions,
                                                      const Mat<T>& word_states,
                                                      const std::vector<RowVec<T>>& cameras) {
  text_tapes_.resize(1);
  model_.SmallMlpForward(layout_->text_mlp, params, word_states, &text_tapes_[0]);
  E_ = text_tapes_[0].output();
  std::vector<RowVec<T>> cams = cameras;
  if (cams.empty()) cams.push_back(RowVec<T>::Zero(kCameraDescriptorSize));
  Forward(params, positions, E_, static_cast<int>(cams.size()), cams);
  return logits_;
}

template <typename T>
StepLosses FieldObjective<T>::Evaluate(const T* params, const StepProblem<T>& pb, LogitRenderer<T>& renderer,
                                       T* grads) {
  const FieldLayout& l = *layout_;
  const CamFusion fusion = l.config.cam_fusion;
  const Index d = l.config.dim;
  const Index n = static_cast<Index>(l.num_gaussians);
  const size_t nq = pb.word_states.size();
  const int num_views = static_cast<int>(pb.views.size());
  CARF_ASSERT(pb.query >= 0 && static_cast<size_t>(pb.query) < nq && pb.objects.size() == nq && num_views > 0);
  const bool contrastive = pb.lambda_con > 0 && nq > 1 &&
                           std::any_of(pb.objects.begin(), pb.objects.end(),
                                       [&](int o) { return o != pb.objects[static_cast<size_t>(pb.query)]; });
  const bool lerf = contrastive && l.config.selection == Selection::kLerf;
  StepLosses losses;

  // Text branch: the step's query always; every query for the contrastive
  // loss, and the canonical phrases for LERF-style selection.
  const size_t ncanon = lerf ? pb.canonical_states.size() : 0;
  text_tapes_.resize(nq + ncanon);
  for (size_t k = 0; k < nq + ncanon; ++k) {
    if (!contrastive && k != static_cast<size_t>(pb.query)) continue;
    const Mat<T>& states = k < nq ? *pb.word_states[k] : *pb.canonical_states[k - nq];
    model_.SmallMlpForward(l.text_mlp, params, states, &text_tapes_[k]);
  }
  E_ = text_tapes_[static_cast<size_t>(pb.query)].output();
  std::vector<RowVec<T>> cameras;
  for (const ViewTerm<T>& v : pb.views) cameras.push_back(v.camera);
  Forward(params, *pb.positions, E_, num_views, cameras);

  // Renders and BCE-with-logits against the soft masks.
  dlogits_.resize(static_cast<size_t>(num_views));
  for (int v = 0; v < num_views; ++v) {
    const ViewTerm<T>& term = pb.views[static_cast<size_t>(v)];
    renderer.Render(term.view, logits_[static_cast<size_t>(v)].data(), &image_);
    const size_t pixels = image_.size();
    CARF_ASSERT(pixels == renderer.Pixels(term.view) && pixels > 0);
    double bce = 0;
    dimage_.resize(pixels);
    const T scale = static_cast<T>(pb.lambda_2view * term.weight / static_cast<double>(pixels));
    for (size_t p = 0; p < pixels; ++p) {
      const T m = image_[p], y = term.mask[p];
      bce += static_cast<double>(SoftplusT(m) - y * m);
      dimage_[p] = (Sigmoid(m) - y) * scale;
    }
    bce /= static_cast<double>(pixels);
    losses.bce.push_back(bce);
    losses.two_view += term.weight * bce;
    if (grads) renderer.Backward(term.view, dimage_.data(), &dlogits_[static_cast<size_t>(v)]);
  }

  // Contrastive loss over the queries, pooled over the top-tau Gaussians of pass 0.
  const Mat<T>& g0 = passes_[0].tape.g;
  std::vector<Eigen::RowVectorXd> et(nq + ncanon);
  std::vector<Eigen::RowVectorXd> det;
  Eigen::RowVectorXd dfg;
  std::vector<size_t> top;
  if (contrastive) {
    for (size_t k = 0; k < nq + ncanon; ++k) et[k] = text_tapes_[k].output().colwise().mean().template cast<double>();
    const Eigen::RowVectorXd& eq = et[static_cast<size_t>(pb.query)];
    scores_.resize(static_cast<size_t>(n));
    // Cosines against unit text vectors: per Gaussian one norm and 1 + |canonical| dots, no temporaries.
    const Eigen::RowVectorXd uq = eq / std::max(eq.norm(), 1e-12);
    std::vector<Eigen::RowVectorXd> ucanon;
    for (size_t c = 0; c < ncanon; ++c) ucanon.push_back(et[nq + c] / std::max(et[nq + c].norm(), 1e-12));
    const BlockPartition& part = model_.partition();
    ForEachBlock(part, [&](int b) {
      for (size_t r = part.begin(b); r < part.end(b); ++r) {
        const auto gi = g0.row(static_cast<Index>(r)).template cast<double>();
        const double inv = 1.0 / std::max(gi.norm(), 1e-12);
        const double cq = gi.dot(uq) * inv;
        double worst = -1e300;
        // LERF relevancy min_k exp(cq) / (exp(cq) + exp(ck)) = sigmoid(cq - max_k ck): rank by cq - max ck.
        for (const Eigen::RowVectorXd& u : ucanon) worst = std::max(worst, gi.dot(u) * inv);
        scores_[r] = lerf ? cq - worst : cq;
      }
    });
    const size_t k = std::max<size_t>(1, static_cast<size_t>(std::ceil(pb.tau * static_cast<double>(n))));
    top = TopIndices(scores_, k);
    losses.pooled = top.size();
    Eigen::RowVectorXd fg = Eigen::RowVectorXd::Zero(d);
    for (size_t i : top) fg += g0.row(static_cast<Index>(i)).template cast<double>();
    fg /= static_cast<double>(top.size());
    const double temp = l.config.contrastive_temperature;
    std::vector<double> s(nq);
    for (size_t q = 0; q < nq; ++q) s[q] = Cosine(fg, et[q]) / temp;
    const int obj = pb.objects[static_cast<size_t>(pb.query)];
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
    const double log_z = amax + std::log(sum);
    losses.contrastive = Softplus(log_z);
    if (grads) {
      // dL/d(s_n - s_p) = exp(s_n - s_p) / (1 + Z) = exp(s_n - s_p - L).
      std::vector<double> ds(nq, 0.0);
      for (size_t p = 0; p < nq; ++p) {
        if (pb.objects[p] != obj) continue;
        for (size_t q = 0; q < nq; ++q) {
          if (pb.objects[q] == obj) continue;
          const double w = std::exp(s[q] - s[p] - losses.contrastive);
          ds[q] += w;
          ds[p] -= w;
        }
      }
      dfg = Eigen::RowVectorXd::Zero(d);
      det.assign(nq, Eigen::RowVectorXd());
      for (size_t q = 0; q < nq; ++q) {
        det[q] = Eigen::RowVectorXd::Zero(d);
        CosineBackward(fg, et[q], pb.lambda_con * ds[q] / temp, &dfg, &det[q]);
      }
    }
  }
  losses.total = pb.lambda_2view * losses.two_view + pb.lambda_con * losses.contrastive;
  if (!grads) return losses;

  // Backward: logits -> g, word sums and camera embeddings.
  Mat<T> dfcam;
  if (l.config.uses_camera()) dfcam.setZero(num_views, d);
  dG_.setZero(n, d);
  dP_.setZero(n, d);
  Mat<T> dEq = Mat<T>::Zero(E_.rows(), d);
  for (size_t p = 0; p < passes_.size(); ++p) {
    Pass& pass = passes_[p];
    ColVec<T>& dm = dm_;
    dm.setZero(n);
    RowVec<T> debar = RowVec<T>::Zero(d);
    for (int v = 0; v < num_views; ++v) {
      if (passes_.size() > 1 && static_cast<size_t>(v) != p) continue;
      // dlogits_ are plain vectors: summed in index order (an Eigen reduction over
      // a mapped, arbitrarily aligned array would round by its address).
      const std::vector<T>& dmv = dlogits_[static_cast<size_t>(v)];
      double sum = 0;
      for (Index i = 0; i < n; ++i) {
        dm[i] += dmv[static_cast<size_t>(i)];
        sum += dmv[static_cast<size_t>(i)];
      }
      const T total = static_cast<T>(sum);
      if (fusion == CamFusion::kMlp) {
        debar += total * camera_tape_.output().row(v);
        dfcam.row(v) += total * pass.ebar;
      } else if (fusion == CamFusion::kPost) {
        RowVecMap<T>(grads + l.post.w, d) += total * camera_tape_.output().row(v);
        grads[l.post.b] += total;
        dfcam.row(v) += total * ConstRowVecMap<T>(params + l.post.w, d);
      }
    }
    dg_.noalias() = dm * pass.ebar;
    debar.noalias() += dm.transpose() * pass.tape.g;
    if (p == 0 && contrastive) {
      const RowVec<T> share = (dfg / static_cast<double>(top.size())).template cast<T>();
      for (size_t i : top) dg_.row(static_cast<Index>(i)) += share;
    }
    Mat<T>& dE = dE_;
    dE.resize(pass.tape.E.rows(), d);
    dE.rowwise() = debar;
    model_.InteractionBackward(params, gaussians_, pass.tape, dg_, &dG_, &dP_, &dE, grads);
    if (fusion == CamFusion::kLang) dfcam.row(static_cast<Index>(p)) += dE.colwise().sum();
    dEq += dE;
  }
  model_.GaussiansBackward(params, *pb.positions, gaussians_, dG_, dP_, grads);

  // Text branch: the step's query gets its interaction gradient; every query
  // its share of the contrastive gradient through the mean of its words.
  for (size_t k = 0; k < nq; ++k) {
    const bool is_query = k == static_cast<size_t>(pb.query);
    if (!is_query && !contrastive) continue;
    const Mat<T>& out = text_tapes_[k].output();
    Mat<T> dE = is_query ? dEq : Mat<T>::Zero(out.rows(), d);
    if (contrastive) dE.rowwise() += (det[k] / static_cast<double>(out.rows())).template cast<T>();
    model_.SmallMlpBackward(l.text_mlp, params, *pb.word_states[k], text_tapes_[k], dE, grads, nullptr);
  }
  if (l.config.uses_camera()) {
    model_.SmallMlpBackward(l.camera_mlp, params, camera_in_, camera_tape_, dfcam, grads, nullptr);
  }
  return losses;
}

template class FieldObjective<float>;
template class FieldObjective<double>;

}  // namespace carf::refer
