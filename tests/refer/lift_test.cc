// Lifted votes (lift.h) against a naive loop over every pixel's compositing
// weights, through both of ViewRenderer's paths (captured weights and the
// rasterizer), with more masks on one view than one back-projection holds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "carf/core/error.h"
#include "carf/refer/lift.h"
#include "carf/splat/weight_cache.h"
#include "recon/synthetic_scene.h"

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
    s.cameras.push_back(recon::testing::LookAtCamera(Eigen::Vector3d(3 * std::cos(a), -0.5, 3 * std::sin(a)), w, h, 40));
  }
  splat::RasterCamera away = recon::testing::LookAtCamera(Eigen::Vector3d(3, 0, 0), w, h, 40);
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


// A mask the votes of all views confirm agrees with their render; one the
// segmenter got wrong (empty where the object is) does not.
TEST(LiftTest, MaskAgreementIsHighForConsistentMasksAndLowForAWrongOne) {
  LiftScene s = MakeLiftScene();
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
  s.set.queries = {tq};
  ViewRenderer renderer(s.gaussians, s.cameras);
  const std::vector<QueryVotes> votes = ComputeLiftVotes(s.set, renderer);
  MeasureMaskAgreement(votes, renderer, &s.set);
  ASSERT_EQ(s.set.queries[0].agreement.size(), 4u);
  for (float a : s.set.queries[0].agreement) EXPECT_GT(a, 0.9f);
  const std::vector<uint8_t> empty(tq.masks[0].size(), 0);
  EXPECT_EQ(LiftMaskAgreement(votes[0], 0, empty, renderer), 0.0);
}

}  // namespace
}  // namespace carf::refer
