// Lifted votes (lift.h) against a naive loop over every pixel's compositing
// weights, through both of ViewRenderer's paths (captured weights and the
// rasterizer), with more masks on one view than one back-projection holds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include <Eigen/Geometry>

#include "carf/core/error.h"
#include "carf/refer/lift.h"
#include "carf/refer/lift_guard.h"
#include "carf/refer/trainer.h"
#include "carf/splat/weight_cache.h"
#include "gs_train/synthetic_scene.h"

namespace carf::refer {
namespace {

struct LiftScene {
  splat::GaussianSet gaussians;
  std::vector<splat::RasterCamera> cameras;
  TrainingSet set;
};

// 200 random blobs, 4 views around them and a 5th looking away; 33 queries
// with random soft masks: all on view 0 (two back-projection chunks), some
// on the others, one only on the view that looks away.
LiftScene MakeLiftScene() {
  LiftScene s;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  const size_t n = 200;
  s.gaussians.sh_degree = 0;
  s.gaussians.Resize(n);
  for (size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      s.gaussians.means[i * 3 + a] = static_cast<float>(0.6 * u(rng));
      s.gaussians.log_scales[i * 3 + a] = static_cast<float>(std::log(0.08 + 0.04 * u(rng)));
      s.gaussians.sh[i * 3 + a] = 0.5f;
    }
    s.gaussians.logit_opacities[i] = static_cast<float>(1.0 + u(rng));
  }
  const int w = 24, h = 18;
  for (int v = 0; v < 4; ++v) {
    const double a = 2 * M_PI * v / 4;
    s.cameras.push_back(gs_train::testing::LookAtCamera(Eigen::Vector3d(3 * std::cos(a), -0.5, 3 * std::sin(a)), w, h, 40));
  }
  splat::RasterCamera away = gs_train::testing::LookAtCamera(Eigen::Vector3d(3, 0, 0), w, h, 40);
  away.cam_from_world_translation[2] -= 10;  // everything behind the camera
  s.cameras.push_back(away);
  s.set.positions = Mat<float>::Zero(static_cast<Eigen::Index>(n), 3);
  for (const splat::RasterCamera& c : s.cameras) {
    TrainView tv;
    tv.width = c.width;
    tv.height = c.height;
    s.set.views.push_back(tv);
  }
  std::uniform_int_distribution<int> byte(0, 255);
  for (int q = 0; q < 33; ++q) {
    TrainQuery tq;
    tq.id = "q" + std::to_string(q);
    tq.mask_views = q == 32 ? std::vector<int>{4} : q % 3 == 0 ? std::vector<int>{0, 1, 2, 3} : std::vector<int>{0, 2};
    for (size_t k = 0; k < tq.mask_views.size(); ++k) {
      std::vector<uint8_t> m(static_cast<size_t>(w * h));
      for (uint8_t& b : m) b = static_cast<uint8_t>(byte(rng));
      tq.masks.push_back(m);
    }
    s.set.queries.push_back(tq);
  }
  return s;
}

TEST(LiftTest, VotesMatchANaiveLoopOverEveryPixelsWeights) {
  LiftScene s = MakeLiftScene();
  ViewRenderer cached(s.gaussians, s.cameras);
  ASSERT_EQ(cached.CaptureWeights({0, 1, 2, 3, 4}, size_t{1} << 30), 5u);
  ViewRenderer raster(s.gaussians, s.cameras);
  const std::vector<QueryVotes> a = ComputeLiftVotes(s.set, cached);
  const std::vector<QueryVotes> b = ComputeLiftVotes(s.set, raster);
  const size_t n = s.gaussians.size();
  size_t checked = 0;
  for (size_t q = 0; q < s.set.queries.size(); ++q) {
    // Naive: every pixel's (Gaussian, weight) entries, in double.
    std::vector<double> num(n, 0.0), den(n, 0.0);
    const TrainQuery& tq = s.set.queries[q];
    for (size_t k = 0; k < tq.mask_views.size(); ++k) {
      const splat::CompositingWeights& w = *cached.weights(tq.mask_views[k]);
      for (size_t p = 0; p + 1 < w.offsets.size(); ++p) {
        for (uint64_t e = w.offsets[p]; e < w.offsets[p + 1]; ++e) {
          num[w.ids[e]] += w.weights[e] * tq.masks[k][p] / 255.0;
          den[w.ids[e]] += w.weights[e];
        }
      }
    }
    for (size_t i = 0; i < n; ++i) {
      const double t = den[i] > 0 ? num[i] / den[i] : 0.0;
      EXPECT_NEAR(a[q].support[i], den[i], 1e-4 * (1 + den[i])) << q << " " << i;
      EXPECT_NEAR(b[q].support[i], den[i], 1e-4 * (1 + den[i])) << q << " " << i;
      if (den[i] > 1e-3) {
        EXPECT_NEAR(a[q].vote[i], t, 1e-4) << q << " " << i;
        EXPECT_NEAR(b[q].vote[i], t, 1e-4) << q << " " << i;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 32u * 50u);  // most Gaussians are seen by the masked views
  // The query masked only on the view that sees nothing has no support at all.
  EXPECT_EQ(a[32].total_support(), 0.0);
  EXPECT_EQ(b[32].total_support(), 0.0);
  for (float l : LiftLogits(a[32])) EXPECT_EQ(l, -1.0f);
}

TEST(LiftTest, LogitsFollowTheMajorityOfTheWeight) {
  QueryVotes v;
  v.vote = {0.9f, 0.5f, 0.51f, 0.2f, 0.9f};
  v.support = {1.0f, 2.0f, 0.3f, 5.0f, 0.0f};
  EXPECT_EQ(LiftLogits(v), (std::vector<float>{1, -1, 1, -1, -1}));
}


// A query whose object is the Gaussians at x > 0, with exact masks on the 4
// views that see the blobs (the lift's own majority rule).
TrainQuery HalfQuery(const LiftScene& s) {
  const size_t n = s.gaussians.size();
  std::vector<float> sign(n);
  for (size_t i = 0; i < n; ++i) sign[i] = s.gaussians.means[i * 3] > 0 ? 1.0f : -1.0f;
  TrainQuery tq;
  tq.id = "half";
  for (int v = 0; v < 4; ++v) {
    splat::RasterContext<float> ctx;
    splat::RasterOutput<float> out;
    splat::RasterizeForward(splat::FeatureInputs(s.gaussians, sign.data(), 1), s.cameras[static_cast<size_t>(v)],
                            splat::RasterOptions{}, &ctx, &out);
    std::vector<uint8_t> m(out.image.size());
    for (size_t p = 0; p < m.size(); ++p) m[p] = out.image[p] > 0 ? 255 : 0;
    tq.mask_views.push_back(v);
    tq.masks.push_back(m);
  }
  return tq;
}

// A mask the votes of all views confirm agrees with their render; one the
// segmenter got wrong (empty where the object is) does not.
TEST(LiftTest, MaskAgreementIsHighForConsistentMasksAndLowForAWrongOne) {
  LiftScene s = MakeLiftScene();
  const TrainQuery tq = HalfQuery(s);
  s.set.queries = {tq};
  ViewRenderer renderer(s.gaussians, s.cameras);
  const std::vector<QueryVotes> votes = ComputeLiftVotes(s.set, renderer);
  MeasureMaskAgreement(votes, renderer, &s.set);
  ASSERT_EQ(s.set.queries[0].agreement.size(), 4u);
  for (float a : s.set.queries[0].agreement) EXPECT_GT(a, 0.9f);
  const std::vector<uint8_t> empty(tq.masks[0].size(), 0);
  EXPECT_EQ(LiftMaskAgreement(votes[0], 0, empty, renderer), 0.0);
}

// --view-agreement: a drawn view's render term weighs its mask's agreement
// with the votes, so a view where the segmenter failed (here: an empty mask
// on view 0) counts for nothing; without the flag every view weighs 1.
TEST(LiftTest, ViewAgreementWeighsEachDrawnViewByItsMasksAgreement) {
  LiftScene s = MakeLiftScene();
  TrainQuery tq = HalfQuery(s);
  std::fill(tq.masks[0].begin(), tq.masks[0].end(), uint8_t{0});
  s.set.queries = {tq};
  ViewRenderer renderer(s.gaussians, s.cameras);
  const std::vector<QueryVotes> votes = ComputeLiftVotes(s.set, renderer);
  s.set.votes = MakeVoteTargets(votes, /*balanced=*/false);
  MeasureMaskAgreement(votes, renderer, &s.set);
  const std::vector<float>& agreement = s.set.queries[0].agreement;
  ASSERT_EQ(agreement.size(), 4u);
  EXPECT_EQ(agreement[0], 0.0f);
  for (int v = 1; v < 4; ++v) EXPECT_GT(agreement[static_cast<size_t>(v)], 0.5f);
  for (bool on : {false, true}) {
    TrainOptions o;
    o.views = 1;
    o.queries_per_step = 1;
    o.view_agreement = on;
    StepSampler sampler(o, s.set);
    fitting::Rng rng(3);
    std::set<int> drawn;
    for (int step = 0; step < 40; ++step) {
      StepProblem<float> pb;
      const StepReport r = sampler.Sample(step, rng, &pb);
      ASSERT_EQ(pb.terms.size(), 1u);
      ASSERT_EQ(pb.terms[0].views.size(), 1u);
      const int v = pb.terms[0].views[0].view;
      drawn.insert(v);
      EXPECT_DOUBLE_EQ(pb.terms[0].views[0].weight, on ? agreement[static_cast<size_t>(v)] : 1.0) << "view " << v;
      EXPECT_EQ(r.views[0][0], v);
    }
    EXPECT_EQ(drawn.size(), 4u);  // every view drawn: the weight is what changes, not the draw
  }
}

// The batched agreements (every query of a view rendered together, both
// renderer paths) are the single renders' own.
TEST(LiftTest, BatchedAgreementsMatchOneRenderPerMask) {
  LiftScene s = MakeLiftScene();
  ViewRenderer cached(s.gaussians, s.cameras);
  cached.CaptureWeights({0, 1, 2, 3, 4}, size_t{1} << 30);
  ViewRenderer raster(s.gaussians, s.cameras);
  const std::vector<QueryVotes> votes = ComputeLiftVotes(s.set, cached);
  const MaskWeights a = MaskAgreements(votes, s.set, cached), b = MaskAgreements(votes, s.set, raster);
  for (size_t q = 0; q < votes.size(); ++q) {
    const TrainQuery& tq = s.set.queries[q];
    ASSERT_EQ(a[q].size(), tq.mask_views.size());
    for (size_t k = 0; k < tq.mask_views.size(); ++k) {
      const double single = LiftMaskAgreement(votes[q], tq.mask_views[k], tq.masks[k], raster);
      EXPECT_NEAR(a[q][k], single, 1e-6) << q << " " << k;
      EXPECT_NEAR(b[q][k], single, 1e-6) << q << " " << k;
    }
  }
}

// A mask's weight scales its terms: weight 0 is the mask left out, weight 2
// on every mask doubles the support and keeps the votes.
TEST(LiftTest, MaskWeightsScaleEachMasksTerms) {
  LiftScene s = MakeLiftScene();
  ViewRenderer renderer(s.gaussians, s.cameras);
  renderer.CaptureWeights({0, 1, 2, 3, 4}, size_t{1} << 30);
  MaskWeights w(s.set.queries.size()), twice(s.set.queries.size());
  for (size_t q = 0; q < w.size(); ++q) {
    w[q].assign(s.set.queries[q].mask_views.size(), 1.0f);
    twice[q].assign(s.set.queries[q].mask_views.size(), 2.0f);
  }
  w[0][1] = 0;  // query 0 is masked on views 0..3: drop view 1's mask
  TrainingSet without = s.set;
  without.queries[0].mask_views.erase(without.queries[0].mask_views.begin() + 1);
  without.queries[0].masks.erase(without.queries[0].masks.begin() + 1);
  const std::vector<QueryVotes> a = ComputeLiftVotes(s.set, renderer, &w);
  const std::vector<QueryVotes> b = ComputeLiftVotes(without, renderer);
  const std::vector<QueryVotes> plain = ComputeLiftVotes(s.set, renderer);
  const std::vector<QueryVotes> doubled = ComputeLiftVotes(s.set, renderer, &twice);
  for (size_t i = 0; i < s.gaussians.size(); ++i) {
    EXPECT_NEAR(a[0].support[i], b[0].support[i], 1e-5) << i;
    EXPECT_NEAR(a[0].vote[i], b[0].vote[i], 1e-5) << i;
    EXPECT_NEAR(doubled[3].support[i], 2 * plain[3].support[i], 1e-5) << i;
    EXPECT_NEAR(doubled[3].vote[i], plain[3].vote[i], 1e-5) << i;
  }
}

// A mask on the wrong object in one view pulls the single vote; the re-vote
// weighs it by its agreement, and the votes move back towards the truth.
TEST(LiftTest, TheRevoteDiscountsAMaskOnTheWrongObject) {
  LiftScene s = MakeLiftScene();
  const TrainQuery truth = HalfQuery(s);
  // Each view's exact mask twice, and on view 1 the other half too (a distractor).
  TrainQuery noisy = truth;
  for (int v = 0; v < 4; ++v) {
    noisy.mask_views.push_back(v);
    noisy.masks.push_back(truth.masks[static_cast<size_t>(v)]);
  }
  noisy.mask_views.push_back(1);
  noisy.masks.push_back(truth.masks[1]);
  for (uint8_t& b : noisy.masks.back()) b = static_cast<uint8_t>(255 - b);
  s.set.queries = {noisy};
  ViewRenderer renderer(s.gaussians, s.cameras);
  renderer.CaptureWeights({0, 1, 2, 3, 4}, size_t{1} << 30);
  LiftOptions one;
  one.revote = 0;
  one.pool_objects = false;
  LiftOptions re = one;
  re.revote = 1;
  const std::vector<QueryVotes> single = Lift(s.set, renderer, one), revoted = Lift(s.set, renderer, re);
  const MaskWeights agreement = MaskAgreements(single, s.set, renderer);
  ASSERT_EQ(agreement[0].size(), 9u);
  for (size_t k = 0; k < 8; ++k) EXPECT_LT(agreement[0][8], agreement[0][k]) << k;
  // The re-vote is the vote weighted by those agreements.
  const std::vector<QueryVotes> weighted = ComputeLiftVotes(s.set, renderer, &agreement);
  EXPECT_EQ(revoted[0].vote, weighted[0].vote);
  // The distractor's pull on the votes: their distance from the truth (1 on the
  // half at x > 0, 0 elsewhere) over the Gaussians the views see.
  double err_single = 0, err_revoted = 0;
  for (size_t i = 0; i < s.gaussians.size(); ++i) {
    if (single[0].support[i] < 0.1) continue;
    const double t = s.gaussians.means[i * 3] > 0 ? 1.0 : 0.0;
    err_single += std::fabs(single[0].vote[i] - t);
    err_revoted += std::fabs(revoted[0].vote[i] - t);
  }
  EXPECT_LT(err_revoted, 0.8 * err_single) << err_single << " " << err_revoted;
}

// The queries of one object take their evidence together; another object's
// query keeps its own.
TEST(LiftTest, PoolingByObjectSumsTheEvidenceOfItsQueries) {
  LiftScene s = MakeLiftScene();
  s.set.queries.resize(3);
  s.set.objects = {"a", "b"};
  s.set.queries[0].object = 0;
  s.set.queries[1].object = 0;
  s.set.queries[2].object = 1;
  ViewRenderer renderer(s.gaussians, s.cameras);
  const std::vector<QueryVotes> votes = ComputeLiftVotes(s.set, renderer);
  std::vector<QueryVotes> pooled = votes;
  PoolVotesByObject(s.set, &pooled);
  for (size_t i = 0; i < s.gaussians.size(); ++i) {
    const double c = votes[0].support[i] + votes[1].support[i];
    const double t = c > 0 ? (votes[0].vote[i] * votes[0].support[i] + votes[1].vote[i] * votes[1].support[i]) / c : 0;
    for (int q : {0, 1}) {
      EXPECT_NEAR(pooled[static_cast<size_t>(q)].support[i], c, 1e-4 * (1 + c)) << i;
      EXPECT_NEAR(pooled[static_cast<size_t>(q)].vote[i], t, 1e-5) << i;
    }
    EXPECT_EQ(pooled[2].vote[i], votes[2].vote[i]);
    EXPECT_EQ(pooled[2].support[i], votes[2].support[i]);
  }
}

// The guard: two phrasings of one object whose field renders as the lift
// does keep the field; an object the field lost (every logit negative) goes
// to the lift; a field a little better than the lift keeps the field.
TEST(LiftTest, TheGuardGivesALostObjectToTheLift) {
  LiftScene s = MakeLiftScene();
  const TrainQuery half = HalfQuery(s);
  TrainQuery other = half;  // the complement: the Gaussians at x <= 0
  for (std::vector<uint8_t>& m : other.masks) {
    for (uint8_t& b : m) b = static_cast<uint8_t>(255 - b);
  }
  s.set.objects = {"right", "left"};
  s.set.queries = {half, half, other};
  s.set.queries[2].object = 1;
  ViewRenderer renderer(s.gaussians, s.cameras);
  const std::vector<QueryVotes> lift = ComputeLiftVotes(s.set, renderer);
  std::vector<std::vector<float>> field = {LiftLogits(lift[0]), LiftLogits(lift[1]),
                                           std::vector<float>(s.gaussians.size(), -1.0f)};
  const GuardDecision d = GuardByObject(s.set, renderer, lift, field);
  EXPECT_EQ(d.use_lift, (std::vector<char>{0, 0, 1}));
  EXPECT_DOUBLE_EQ(d.field_agreement[0], d.lift_agreement[0]);
  EXPECT_DOUBLE_EQ(d.field_agreement[0], d.field_agreement[1]);  // one object, one decision
  EXPECT_EQ(d.field_agreement[2], 0.0);                          // nothing rendered as the object
  EXPECT_GT(d.lift_agreement[2], 0.5);  // (the complement masks also hold the empty pixels)
  EXPECT_GT(d.z[2], kGuardZ);
  // The field beats the lift where the lift is made worse: it keeps the object.
  std::vector<QueryVotes> worse = lift;
  for (size_t i = 0; i < s.gaussians.size(); i += 7) worse[2].vote[i] = 1.0f - worse[2].vote[i];
  field[2] = LiftLogits(lift[2]);
  const GuardDecision e = GuardByObject(s.set, renderer, worse, field);
  EXPECT_EQ(e.use_lift[2], 0);
  EXPECT_LT(e.lift_agreement[2], e.field_agreement[2]);
  // The lift's agreements measured beforehand (as --view-agreement leaves them
  // in the training set) decide exactly as the guard's own measurement.
  const MaskWeights measured = MaskAgreements(worse, s.set, renderer);
  const GuardDecision f = GuardByObject(s.set, renderer, worse, field, &measured);
  EXPECT_EQ(f.use_lift, e.use_lift);
  EXPECT_EQ(f.z, e.z);
  EXPECT_EQ(f.lift_agreement, e.lift_agreement);
  // ... and they are what the guard uses: the lost object of the first case
  // stays with the field when the lift is said to agree with none of its masks.
  std::vector<std::vector<float>> lost = field;
  lost[2].assign(s.gaussians.size(), -1.0f);
  MaskWeights none = MaskAgreements(lift, s.set, renderer);
  for (std::vector<float>& a : none) std::fill(a.begin(), a.end(), 0.0f);
  EXPECT_EQ(GuardByObject(s.set, renderer, lift, lost).use_lift[2], 1);
  EXPECT_EQ(GuardByObject(s.set, renderer, lift, lost, &none).use_lift[2], 0);
}

// The fit's first Adam step moves each logit by lr against the sign of the
// objective's gradient (checked by central differences of the objective the
// fit reports), and its objective falls step by step.
TEST(LiftTest, TheFitDescendsTheRenderedBceAlongItsGradient) {
  LiftScene s = MakeLiftScene();
  TrainQuery tq = HalfQuery(s);
  for (auto& m : tq.masks) {
    for (size_t p = 0; p < m.size(); ++p) m[p] = static_cast<uint8_t>(p % 7 == 0 ? 128 : m[p]);  // soft pixels
  }
  s.set.queries = {tq};
  ViewRenderer renderer(s.gaussians, s.cameras);
  renderer.CaptureWeights({0, 1, 2, 3, 4}, size_t{1} << 30);
  const std::vector<QueryVotes> start = ComputeLiftVotes(s.set, renderer);
  auto objective_at = [&](const std::vector<float>& logit) {
    std::vector<QueryVotes> v = start;
    v[0].logit = logit;
    return FitLiftLogits(s.set, renderer, 1, 1e-3, &v)[0];
  };
  std::vector<QueryVotes> stepped = start;
  const double lr = 1e-3;
  FitLiftLogits(s.set, renderer, 1, lr, &stepped);
  const std::vector<float> base = LiftLogits(start[0]);
  size_t checked = 0;
  for (size_t i = 0; i < s.gaussians.size() && checked < 12; ++i) {
    if (start[0].support[i] < 0.5) continue;
    const float h = 1e-2f;
    std::vector<float> plus = base, minus = base;
    plus[i] += h;
    minus[i] -= h;
    const double g = (objective_at(plus) - objective_at(minus)) / (2 * h);
    if (std::fabs(g) < 1e-5) continue;
    const double moved = stepped[0].logit[i] - base[i];
    EXPECT_NEAR(std::fabs(moved), lr, 1e-6) << i;
    EXPECT_LT(moved * g, 0) << i << " gradient " << g;
    ++checked;
  }
  EXPECT_GE(checked, 6u);
  std::vector<QueryVotes> fitted = start;
  const std::vector<double> history = FitLiftLogits(s.set, renderer, 8, 0.1, &fitted);
  ASSERT_EQ(history.size(), 8u);
  for (size_t k = 1; k < history.size(); ++k) EXPECT_LT(history[k], history[k - 1]) << k;
  EXPECT_EQ(fitted[0].logit.size(), s.gaussians.size());
}

}  // namespace
}  // namespace carf::refer
