// Small random referring-field problems in double precision for the
// gradient checks, and a naive dense reference of the model (design §6,
// written straight from the formulas: no blocks, no reassociation) that the
// production code is measured against.
#pragma once

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "carf/refer/objective.h"

namespace carf::refer::testing {

using MatD = Mat<double>;

inline FieldConfig TinyConfig(CamFusion fusion, Selection selection = Selection::kCosine) {
  FieldConfig c;
  c.feature_dim = 4;
  c.dim = 8;
  c.text_hidden = 6;
  c.feature_mlp = {5, 6};
  c.position_mlp = {4, 6};
  c.text_mlp = {7, 6};
  c.camera_mlp = {5, 6};
  c.cam_fusion = fusion;
  c.selection = selection;
  return c;
}

inline MatD RandomMat(std::mt19937_64& rng, int rows, int cols, double lo = -1, double hi = 1) {
  std::uniform_real_distribution<double> u(lo, hi);
  MatD m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) m(i, j) = u(rng);
  }
  return m;
}

// A dense non-negative "compositing" matrix per view (pixels x N).
class DenseRenderer : public LogitRenderer<double> {
 public:
  std::vector<MatD> weights;
  size_t Pixels(int view) const override { return static_cast<size_t>(weights[static_cast<size_t>(view)].rows()); }
  void Render(int view, const double* logits, std::vector<double>* image) override {
    const MatD& w = weights[static_cast<size_t>(view)];
    image->resize(static_cast<size_t>(w.rows()));
    Eigen::Map<Eigen::VectorXd>(image->data(), w.rows()) = w * Eigen::Map<const Eigen::VectorXd>(logits, w.cols());
  }
  void Backward(int view, const double* dimage, std::vector<double>* dlogits) override {
    const MatD& w = weights[static_cast<size_t>(view)];
    dlogits->resize(static_cast<size_t>(w.cols()));
    Eigen::Map<Eigen::VectorXd>(dlogits->data(), w.cols()) =
        w.transpose() * Eigen::Map<const Eigen::VectorXd>(dimage, w.rows());
  }
};

struct TinyProblem {
  std::unique_ptr<FieldLayout> layout;
  AlignedVector<double> params;
  MatD positions;
  std::vector<MatD> words, canonical;
  std::vector<std::vector<double>> masks;
  DenseRenderer renderer;
  StepProblem<double> problem;
};

inline std::unique_ptr<TinyProblem> MakeTinyProblem(const FieldConfig& config, int num_views, size_t n = 24,
                                                    uint64_t seed = 3, int num_terms = 1) {
  auto t = std::make_unique<TinyProblem>();
  std::mt19937_64 rng(seed);
  t->layout = std::make_unique<FieldLayout>(FieldLayout::Build(config, n));
  InitialiseParams(*t->layout, seed, &t->params);
  // Non-zero features, so that the feature MLP's input gradients are exercised away from zero.
  std::uniform_real_distribution<double> u(-1, 1);
  for (size_t i = 0; i < n * static_cast<size_t>(config.feature_dim); ++i) t->params[t->layout->features + i] = u(rng);
  t->positions = RandomMat(rng, static_cast<int>(n), 3);
  const int lengths[] = {3, 2, 4, 1};
  for (int len : lengths) t->words.push_back(RandomMat(rng, len, config.text_hidden));
  for (int c = 0; c < 2; ++c) t->canonical.push_back(RandomMat(rng, 2, config.text_hidden));
  const int pixels[] = {7, 9, 6, 8, 5, 7, 8, 6};
  for (int v = 0; v < num_views * num_terms; ++v) {
    t->renderer.weights.push_back(RandomMat(rng, pixels[v], static_cast<int>(n), 0.0, 0.3));
    std::vector<double> mask(static_cast<size_t>(pixels[v]));
    for (double& m : mask) m = u(rng) > 0 ? 1.0 : 0.25 * (u(rng) + 1);
    t->masks.push_back(mask);
  }
  StepProblem<double>& p = t->problem;
  p.positions = &t->positions;
  for (const MatD& w : t->words) p.word_states.push_back(&w);
  for (const MatD& w : t->canonical) p.canonical_states.push_back(&w);
  p.objects = {0, 0, 1, 2};
  p.tau = 0.25;
  p.lambda_2view = 1.0;
  p.lambda_con = 0.7;
  const int term_queries[] = {0, 2, 3};
  for (int k = 0; k < num_terms; ++k) {
    QueryTerm<double> qt;
    qt.query = term_queries[k];
    for (int v = 0; v < num_views; ++v) {
      ViewTerm<double> term;
      term.view = k * num_views + v;
      term.weight = num_views == 1 ? 1.0 : (v == 0 ? 0.5 : 0.5 / (num_views - 1));
      term.mask = t->masks[static_cast<size_t>(term.view)].data();
      term.camera = RandomMat(rng, 1, kCameraDescriptorSize);
      qt.views.push_back(term);
    }
    p.terms.push_back(qt);
  }
  return t;
}

// The same problem in float (what training runs), with the dense renderer in float.
class DenseRendererF : public LogitRenderer<float> {
 public:
  std::vector<Eigen::MatrixXf> weights;
  size_t Pixels(int view) const override { return static_cast<size_t>(weights[static_cast<size_t>(view)].rows()); }
  void Render(int view, const float* logits, std::vector<float>* image) override {
    const Eigen::MatrixXf& w = weights[static_cast<size_t>(view)];
    image->resize(static_cast<size_t>(w.rows()));
    Eigen::Map<Eigen::VectorXf>(image->data(), w.rows()) = w * Eigen::Map<const Eigen::VectorXf>(logits, w.cols());
  }
  void Backward(int view, const float* dimage, std::vector<float>* dlogits) override {
    const Eigen::MatrixXf& w = weights[static_cast<size_t>(view)];
    dlogits->resize(static_cast<size_t>(w.cols()));
    Eigen::Map<Eigen::VectorXf>(dlogits->data(), w.cols()) =
        w.transpose() * Eigen::Map<const Eigen::VectorXf>(dimage, w.rows());
  }
};

struct FloatProblem {
  Mat<float> positions;
  std::vector<Mat<float>> words, canonical;
  std::vector<std::vector<float>> masks;
  DenseRendererF renderer;
  AlignedVector<float> params;
  StepProblem<float> problem;
};

inline std::unique_ptr<FloatProblem> ToFloat(const TinyProblem& t) {
  auto f = std::make_unique<FloatProblem>();
  const StepProblem<double>& pd = t.problem;
  f->positions = t.positions.cast<float>();
  for (const MatD& w : t.words) f->words.push_back(w.cast<float>());
  for (const MatD& w : t.canonical) f->canonical.push_back(w.cast<float>());
  for (const auto& m : t.masks) f->masks.emplace_back(m.begin(), m.end());
  for (const MatD& w : t.renderer.weights) f->renderer.weights.push_back(w.cast<float>());
  f->params.assign(t.params.begin(), t.params.end());
  StepProblem<float>& pf = f->problem;
  pf.positions = &f->positions;
  for (const Mat<float>& w : f->words) pf.word_states.push_back(&w);
  for (const Mat<float>& w : f->canonical) pf.canonical_states.push_back(&w);
  pf.objects = pd.objects;
  pf.tau = pd.tau;
  pf.lambda_2view = pd.lambda_2view;
  pf.lambda_con = pd.lambda_con;
  for (const QueryTerm<double>& qt : pd.terms) {
    QueryTerm<float> q;
    q.query = qt.query;
    for (const ViewTerm<double>& v : qt.views) {
      ViewTerm<float> vf;
      vf.view = v.view;
      vf.weight = v.weight;
      vf.mask = f->masks[static_cast<size_t>(v.view)].data();
      vf.camera = v.camera.cast<float>();
      q.views.push_back(vf);
    }
    pf.terms.push_back(q);
  }
  return f;
}

// ---- The naive reference ----------------------------------------------------

inline MatD RefMlp(const MlpSlots& mlp, const double* p, const MatD& x) {
  MatD h = x;
  for (size_t k = 0; k < mlp.size(); ++k) {
    const LinearSlot& s = mlp[k];
    MatD w = Eigen::Map<const MatD>(p + s.w, s.in, s.out);
    MatD y = h * w;
    if (s.has_bias) {
      for (int i = 0; i < y.rows(); ++i) y.row(i) += Eigen::Map<const Eigen::RowVectorXd>(p + s.b, s.out);
    }
    if (k + 1 < mlp.size()) y = y.cwiseMax(0.0);
    h = y;
  }
  return h;
}

inline MatD RefLinear(const LinearSlot& s, const double* p, const MatD& x) {
  MatD y = x * Eigen::Map<const MatD>(p + s.w, s.in, s.out);
  if (s.has_bias) {
    for (int i = 0; i < y.rows(); ++i) y.row(i) += Eigen::Map<const Eigen::RowVectorXd>(p + s.b, s.out);
  }
  return y;
}

inline MatD RefSoftmaxRows(const MatD& s) {
  MatD a = s;
  for (int i = 0; i < a.rows(); ++i) {
    a.row(i) = (a.row(i).array() - a.row(i).maxCoeff()).exp();
    a.row(i) /= a.row(i).sum();
  }
  return a;
}

// g for word embeddings E.
inline MatD RefInteraction(const FieldLayout& l, const double* p, const MatD& G, const MatD& P, const MatD& E) {
  const int d = l.config.dim;
  const MatD A = RefSoftmaxRows(E * G.transpose() * l.config.gaussian_softmax_scale());  // L x N, over Gaussians
  const MatD K = RefLinear(l.k, p, E) + RefLinear(l.kp, p, A * P);
  const MatD V = RefLinear(l.v, p, E);
  const MatD Q = RefLinear(l.q, p, G) + RefLinear(l.qp, p, P);
  const MatD B = RefSoftmaxRows(Q * K.transpose() / std::sqrt(static_cast<double>(d)));
  const MatD H = B * V + G;
  MatD g(H.rows(), d);
  for (int i = 0; i < H.rows(); ++i) {
    const double mean = H.row(i).mean();
    const double var = (H.row(i).array() - mean).square().mean();
    for (int j = 0; j < d; ++j) {
      g(i, j) = (H(i, j) - mean) / std::sqrt(var + l.config.layer_norm_eps) * p[l.ln_gamma + j] + p[l.ln_beta + j];
    }
  }
  return g;
}

// Per-view logits of one query.
inline std::vector<Eigen::VectorXd> RefLogits(const FieldLayout& l, const double* p, const MatD& positions,
                                              const MatD& words, const std::vector<Eigen::RowVectorXd>& cameras,
                                              MatD* g_out = nullptr) {
  const MatD G = RefMlp(l.feature_mlp, p, Eigen::Map<const MatD>(p + l.features, l.num_gaussians, l.config.feature_dim));
  MatD P = RefMlp(l.position_mlp, p, positions);
  for (int i = 0; i < P.rows(); ++i) P.row(i) /= std::max(P.row(i).norm(), 1e-12);
  const MatD E = RefMlp(l.text_mlp, p, words);
  std::vector<Eigen::VectorXd> out;
  for (size_t v = 0; v < cameras.size(); ++v) {
    MatD words_v = E;
    Eigen::RowVectorXd fcam;
    if (l.config.uses_camera()) fcam = RefMlp(l.camera_mlp, p, cameras[v]);
    if (l.config.cam_fusion == CamFusion::kLang) {
      for (int j = 0; j < words_v.rows(); ++j) words_v.row(j) += fcam;
    }
    MatD g = RefInteraction(l, p, G, P, words_v);
    if (l.config.cam_fusion == CamFusion::kMlp) {
      for (int i = 0; i < g.rows(); ++i) g.row(i) += fcam;  // g~ = g + f_cam
    }
    if (g_out && v == 0) *g_out = l.config.cam_fusion == CamFusion::kLang ? g : RefInteraction(l, p, G, P, E);
    Eigen::RowVectorXd esum = words_v.colwise().sum();
    if (l.config.text_mean) esum /= static_cast<double>(words_v.rows());
    if (l.config.logit_scale) esum *= std::exp(p[l.logit_scale]);
    Eigen::VectorXd m = g * esum.transpose();
    if (l.config.cam_fusion == CamFusion::kPost) {
      m.array() += fcam.dot(Eigen::Map<const Eigen::RowVectorXd>(p + l.post.w, l.config.dim)) + p[l.post.b];
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace carf::refer::testing
