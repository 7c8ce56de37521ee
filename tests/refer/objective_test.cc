// The field's forward against the naive dense reference, and its backward
// against central finite differences in double precision, for every camera
// fusion, both selections and 1-3 GCLA views.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <tuple>

#include "refer_test_util.h"

namespace carf::refer {
namespace {

using testing::MakeTinyProblem;
using testing::MatD;
using testing::TinyConfig;

double RefCos(const Eigen::RowVectorXd& a, const Eigen::RowVectorXd& b) {
  return a.dot(b) / (std::max(a.norm(), 1e-12) * std::max(b.norm(), 1e-12));
}

// The loss of one term from the naive reference: BCE of every view plus the contrastive loss.
double RefTermLoss(testing::TinyProblem& t, const QueryTerm<double>& term) {
  const FieldLayout& l = *t.layout;
  const StepProblem<double>& pb = t.problem;
  std::vector<Eigen::RowVectorXd> cams;
  for (const auto& v : term.views) cams.push_back(v.camera);
  MatD g0;
  const auto logits = testing::RefLogits(l, t.params.data(), t.positions, t.words[static_cast<size_t>(term.query)], cams, &g0);
  double two_view = 0;
  for (size_t v = 0; v < term.views.size(); ++v) {
    const Eigen::VectorXd M = t.renderer.weights[static_cast<size_t>(term.views[v].view)] * logits[v];
    double bce = 0;
    for (int p = 0; p < M.size(); ++p) {
      const double w = term.views[v].pixel_weight ? term.views[v].pixel_weight[p] : 1.0;
      bce += w * (std::log1p(std::exp(M[p])) - term.views[v].mask[p] * M[p]);
    }
    two_view += term.views[v].weight * bce / static_cast<double>(M.size());
  }
  const size_t nq = t.words.size();
  std::vector<Eigen::RowVectorXd> et;
  for (size_t k = 0; k < nq; ++k) et.push_back(testing::RefMlp(l.text_mlp, t.params.data(), t.words[k]).colwise().mean());
  std::vector<Eigen::RowVectorXd> canon;
  for (const MatD& c : t.canonical) canon.push_back(testing::RefMlp(l.text_mlp, t.params.data(), c).colwise().mean());
  const size_t n = l.num_gaussians;
  std::vector<double> score(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::RowVectorXd gi = g0.row(static_cast<int>(i));
    score[i] = RefCos(gi, et[static_cast<size_t>(term.query)]);
    if (l.config.selection == Selection::kLerf) {
      double worst = -1e300;
      for (const auto& c : canon) worst = std::max(worst, RefCos(gi, c));
      score[i] -= worst;
    }
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return score[a] > score[b]; });
  const size_t k = static_cast<size_t>(std::ceil(pb.tau * static_cast<double>(n)));
  Eigen::RowVectorXd fg = Eigen::RowVectorXd::Zero(l.config.dim);
  for (size_t j = 0; j < k; ++j) fg += g0.row(static_cast<int>(order[j]));
  fg /= static_cast<double>(k);
  double z = 0;
  const int obj = pb.objects[static_cast<size_t>(term.query)];
  for (size_t p = 0; p < nq; ++p) {
    for (size_t q = 0; q < nq; ++q) {
      if (pb.objects[p] == obj && pb.objects[q] != obj) z += std::exp((RefCos(fg, et[q]) - RefCos(fg, et[p])) / 0.1);
    }
  }
  return pb.lambda_2view * two_view + pb.lambda_con * std::log1p(z);
}

// A step's loss: the mean over its terms.
double RefLoss(testing::TinyProblem& t) {
  double sum = 0;
  for (const auto& term : t.problem.terms) sum += RefTermLoss(t, term);
  return sum / static_cast<double>(t.problem.terms.size());
}

using Case = std::tuple<CamFusion, Selection, int, int>;  // fusion, selection, views, query terms

class ObjectiveTest : public ::testing::TestWithParam<Case> {};

TEST_P(ObjectiveTest, LossMatchesNaiveReference) {
  const auto [fusion, selection, views, terms] = GetParam();
  auto t = MakeTinyProblem(TinyConfig(fusion, selection), views, 24, 3, terms);
  FieldObjective<double> objective(*t->layout, 3);
  const StepLosses losses = objective.Evaluate(t->params.data(), t->problem, t->renderer, nullptr);
  EXPECT_NEAR(losses.total, RefLoss(*t), 1e-10 * std::max(1.0, std::abs(losses.total)));
  EXPECT_GT(losses.contrastive, 0.0);
  EXPECT_EQ(losses.bce.size(), static_cast<size_t>(views * terms));
}

// Every parameter's gradient against central differences (kinks skipped).
void ExpectGradientMatchesFiniteDifferences(testing::TinyProblem& tp, int blocks) {
  testing::TinyProblem* t = &tp;
  FieldObjective<double> objective(*t->layout, blocks);
  std::vector<double> grads(t->params.size(), 0.0);
  objective.Evaluate(t->params.data(), t->problem, t->renderer, grads.data());
  auto loss = [&](AlignedVector<double>& p) {
    return objective.Evaluate(p.data(), t->problem, t->renderer, nullptr).total;
  };
  AlignedVector<double> p = t->params;
  int checked = 0, skipped = 0;
  for (const TensorSlot& slot : t->layout->params.slots()) {
    double worst = 0;
    for (size_t j = 0; j < slot.size; ++j) {
      const size_t i = slot.offset + j;
      auto central = [&](double h) {
        p[i] = t->params[i] + h;
        const double up = loss(p);
        p[i] = t->params[i] - h;
        const double down = loss(p);
        p[i] = t->params[i];
        return (up - down) / (2 * h);
      };
      const double fd = central(1e-5), fd2 = central(2e-5);
      // A top-tau membership or ReLU kink inside the step: not differentiable there.
      // (Relative errors are taken above a floor of 1e-5: the round-off of the
      // differences is about 1e-11, so smaller gradients are compared absolutely.)
      if (std::abs(fd - fd2) > 1e-6 * std::max(1.0, std::abs(fd))) {
        ++skipped;
        continue;
      }
      // The two step sizes' disagreement is the differences' own noise (about
      // 1e-9 with 300 Gaussians): an error within it is not the gradient's.
      const double err = std::max(0.0, std::abs(fd - grads[i]) - std::abs(fd - fd2)) /
                         std::max(1e-5, std::abs(fd) + std::abs(grads[i]));
      worst = std::max(worst, err);
      ++checked;
    }
    EXPECT_LT(worst, 1e-4) << slot.name;
  }
  EXPECT_GT(checked, static_cast<int>(t->params.size() * 9 / 10)) << "skipped " << skipped;
}

TEST_P(ObjectiveTest, GradientMatchesFiniteDifferences) {
  const auto [fusion, selection, views, terms] = GetParam();
  auto t = MakeTinyProblem(TinyConfig(fusion, selection), views, 24, 3, terms);
  ExpectGradientMatchesFiniteDifferences(*t, 3);
}

TEST_P(ObjectiveTest, BlocksOnlyChangeRounding) {
  const auto [fusion, selection, views, terms] = GetParam();
  auto t = MakeTinyProblem(TinyConfig(fusion, selection), views, 100, 3, terms);
  FieldObjective<double> one(*t->layout, 1), three(*t->layout, 3);
  std::vector<double> g1(t->params.size(), 0.0), g3(t->params.size(), 0.0);
  const double l1 = one.Evaluate(t->params.data(), t->problem, t->renderer, g1.data()).total;
  const double l3 = three.Evaluate(t->params.data(), t->problem, t->renderer, g3.data()).total;
  EXPECT_NEAR(l1, l3, 1e-12 * std::abs(l1));
  double scale = 0, diff = 0;
  for (size_t i = 0; i < g1.size(); ++i) {
    scale = std::max(scale, std::abs(g1[i]));
    diff = std::max(diff, std::abs(g1[i] - g3[i]));
  }
  EXPECT_LT(diff, 1e-12 * scale);
}

std::string CaseName(const ::testing::TestParamInfo<Case>& info) {
  return std::string(CamFusionName(std::get<0>(info.param))) + "_" + SelectionName(std::get<1>(info.param)) +
         "_" + std::to_string(std::get<2>(info.param)) + "views_" + std::to_string(std::get<3>(info.param)) + "terms";
}

INSTANTIATE_TEST_SUITE_P(Fusions, ObjectiveTest,
                         ::testing::Values(Case{CamFusion::kNone, Selection::kCosine, 1, 1},
                                           Case{CamFusion::kNone, Selection::kLerf, 1, 1},
                                           Case{CamFusion::kMlp, Selection::kCosine, 2, 1},
                                           Case{CamFusion::kMlp, Selection::kLerf, 3, 1},
                                           Case{CamFusion::kPost, Selection::kCosine, 2, 1},
                                           Case{CamFusion::kLang, Selection::kCosine, 2, 1},
                                           Case{CamFusion::kMlp, Selection::kCosine, 2, 3},
                                           Case{CamFusion::kLang, Selection::kLerf, 2, 2}),
                         CaseName);

// Blocks of several interaction tiles (128 Gaussians each), so that the
// per-tile passes, the pooled rows that cross tiles and the rows added into
// dG, dP tile by tile are checked too (the cases above fit in one tile).
TEST(ObjectiveTest, GradientAcrossTiles) {
  for (CamFusion fusion : {CamFusion::kMlp, CamFusion::kLang}) {
    auto t = MakeTinyProblem(TinyConfig(fusion, Selection::kLerf), 2, 300, 3, 2);
    ExpectGradientMatchesFiniteDifferences(*t, 1);
  }
}

// Gaussians that no view sees get no gradient from the renders (the backward
// skips their rows pass by pass); the ones among them that the contrastive
// loss pools still get its share. Runs of unseen rows inside and across tiles.
TEST(ObjectiveTest, GradientWithUnseenGaussians) {
  for (CamFusion fusion : {CamFusion::kMlp, CamFusion::kLang}) {
    auto t = MakeTinyProblem(TinyConfig(fusion, Selection::kCosine), 2, 300, 4, 2);
    // Each view misses its own Gaussians (so lang's passes, one per view, have
    // different rows), and all miss a run across a tile and a block boundary.
    for (size_t v = 0; v < t->renderer.weights.size(); ++v) {
      MatD& w = t->renderer.weights[v];
      for (Eigen::Index i = 0; i < w.cols(); ++i) {
        if ((i + static_cast<Eigen::Index>(v)) % 5 < 2 || (i >= 120 && i < 200)) w.col(i).setZero();
      }
    }
    ExpectGradientMatchesFiniteDifferences(*t, 2);
  }
}

// The float path (what training runs) against the double path (checked above
// against the reference and finite differences), on several tiles and blocks.
TEST(ObjectiveTest, FloatMatchesDouble) {
  for (CamFusion fusion : {CamFusion::kMlp, CamFusion::kLang, CamFusion::kNone}) {
    auto t = MakeTinyProblem(TinyConfig(fusion, Selection::kCosine), 2, 700, 5, 3);
    const StepProblem<double>& pd = t->problem;
    auto f = testing::ToFloat(*t);
    const StepProblem<float>& pf = f->problem;
    AlignedVector<float>& params = f->params;
    testing::DenseRendererF& renderer = f->renderer;
    FieldObjective<double> od(*t->layout, 2);
    FieldObjective<float> of(*t->layout, 2);
    std::vector<double> gd(t->params.size(), 0.0);
    std::vector<float> gf(t->params.size(), 0.0f);
    const double ld = od.Evaluate(t->params.data(), pd, t->renderer, gd.data()).total;
    const double lf = of.Evaluate(params.data(), pf, renderer, gf.data()).total;
    EXPECT_NEAR(lf, ld, 1e-4 * std::abs(ld)) << CamFusionName(fusion);
    for (const TensorSlot& slot : t->layout->params.slots()) {
      double scale = 0, diff = 0;
      for (size_t j = 0; j < slot.size; ++j) {
        scale = std::max(scale, std::abs(gd[slot.offset + j]));
        diff = std::max(diff, std::abs(gd[slot.offset + j] - static_cast<double>(gf[slot.offset + j])));
      }
      EXPECT_LE(diff, 2e-3 * scale + 1e-7) << CamFusionName(fusion) << " " << slot.name;
    }
  }
}

TEST(ObjectiveTest, LogitsMatchNaiveReference) {
  for (CamFusion fusion : {CamFusion::kNone, CamFusion::kMlp, CamFusion::kPost, CamFusion::kLang}) {
    auto t = MakeTinyProblem(TinyConfig(fusion), 2, 50);
    FieldObjective<double> objective(*t->layout, 4);
    std::vector<RowVec<double>> cams;
    std::vector<Eigen::RowVectorXd> ref_cams;
    for (const auto& v : t->problem.terms[0].views) {
      cams.push_back(v.camera);
      ref_cams.push_back(v.camera);
    }
    const auto got = objective.Logits(t->params.data(), t->positions, t->words[2], cams);
    const auto want = testing::RefLogits(*t->layout, t->params.data(), t->positions, t->words[2], ref_cams);
    ASSERT_EQ(got.size(), want.size());
    for (size_t v = 0; v < got.size(); ++v) {
      for (size_t i = 0; i < got[v].size(); ++i) {
        EXPECT_NEAR(got[v][i], want[v][static_cast<int>(i)], 1e-11) << CamFusionName(fusion) << " view " << v;
      }
    }
  }
}

// Many texts at once (more than one batch of stacked passes, texts of
// different lengths) give each text's own logits.
TEST(ObjectiveTest, LogitsOfTextsMatchNaiveReference) {
  for (CamFusion fusion : {CamFusion::kNone, CamFusion::kMlp, CamFusion::kPost, CamFusion::kLang}) {
    auto t = MakeTinyProblem(TinyConfig(fusion), 2, 50);
    FieldObjective<double> objective(*t->layout, 3);
    std::vector<const Mat<double>*> texts;
    for (size_t k = 0; k < FieldObjective<double>::kLogitsBatch + 3; ++k) texts.push_back(&t->words[k % t->words.size()]);
    const RowVec<double> cam = t->problem.terms[0].views[1].camera;
    const auto got = objective.LogitsOfTexts(t->params.data(), t->positions, texts, cam);
    ASSERT_EQ(got.size(), texts.size());
    for (size_t k = 0; k < texts.size(); ++k) {
      const auto want = testing::RefLogits(*t->layout, t->params.data(), t->positions, *texts[k], {Eigen::RowVectorXd(cam)});
      ASSERT_EQ(got[k].size(), static_cast<size_t>(want[0].size()));
      for (size_t i = 0; i < got[k].size(); ++i) {
        EXPECT_NEAR(got[k][i], want[0][static_cast<int>(i)], 1e-11) << CamFusionName(fusion) << " text " << k;
      }
    }
  }
}

// With --no-cam the logits do not depend on the camera at all; with mlp the
// camera moves every Gaussian's logit by the same amount.
TEST(ObjectiveTest, CameraTermIsOneOffsetPerView) {
  auto t = MakeTinyProblem(TinyConfig(CamFusion::kMlp), 2, 30);
  FieldObjective<double> objective(*t->layout, 2);
  const auto m = objective.Logits(t->params.data(), t->positions, t->words[0],
                                  {t->problem.terms[0].views[0].camera, t->problem.terms[0].views[1].camera});
  const double offset = m[1][0] - m[0][0];
  EXPECT_GT(std::abs(offset), 1e-6);
  for (size_t i = 0; i < m[0].size(); ++i) EXPECT_NEAR(m[1][i] - m[0][i], offset, 1e-12);
}

// The switches of the stable optimiser's model and the vote terms: ebar as
// the words' mean, the scaled softmax over Gaussians, the learned logit scale,
// and per-pixel BCE weights, against the reference and
// finite differences.
TEST(ObjectiveTest, TextMeanAndPixelWeights) {
  for (CamFusion fusion : {CamFusion::kMlp, CamFusion::kLang, CamFusion::kPost}) {
    FieldConfig config = TinyConfig(fusion);
    config.text_mean = true;
    config.scaled_softmax = fusion != CamFusion::kPost;  // both settings of the scale
    config.logit_scale = fusion != CamFusion::kLang;
    auto t = MakeTinyProblem(config, 2, 24, 7, 2);
    if (config.logit_scale) t->params[t->layout->logit_scale] = 0.3;  // away from the initial 0
    std::vector<std::vector<double>> weights;
    for (const auto& term : t->problem.terms) {
      for (const auto& v : term.views) {
        std::vector<double> w(t->renderer.Pixels(v.view));
        for (size_t p = 0; p < w.size(); ++p) w[p] = 0.25 + static_cast<double>((p * 7 + v.view) % 5) * 0.4;
        weights.push_back(w);
      }
    }
    size_t k = 0;
    for (auto& term : t->problem.terms) {
      for (auto& v : term.views) v.pixel_weight = weights[k++].data();
    }
    FieldObjective<double> objective(*t->layout, 2);
    const StepLosses losses = objective.Evaluate(t->params.data(), t->problem, t->renderer, nullptr);
    EXPECT_NEAR(losses.total, RefLoss(*t), 1e-10 * std::max(1.0, std::abs(losses.total))) << CamFusionName(fusion);
    ExpectGradientMatchesFiniteDifferences(*t, 2);
  }
}

TEST(TopIndicesTest, LargestScoresWithTiesToTheLowerIndex) {
  EXPECT_EQ(TopIndices({0.1, 0.9, 0.5, 0.9, -1.0}, 2), (std::vector<size_t>{1, 3}));
  EXPECT_EQ(TopIndices({0.2, 0.2, 0.2}, 2), (std::vector<size_t>{0, 1}));
  EXPECT_EQ(TopIndices({3, 1, 2}, 1), (std::vector<size_t>{0}));
  EXPECT_EQ(TopIndices({3, 1, 2}, 5).size(), 3u);
}

}  // namespace
}  // namespace carf::refer
