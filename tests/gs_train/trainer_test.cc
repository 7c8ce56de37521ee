#include "carf/gs_train/trainer.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/gs_train/init_gaussians.h"
#include "synthetic_scene.h"
#include "training_fixture.h"

namespace carf::gs_train {
namespace {

using testing::MakeSyntheticScene;
using testing::SyntheticScene;
using testing::InitFromModel;
using testing::ShortSchedule;
using testing::Train;

TEST(TrainerTest, NextTrainViewVisitsEveryViewOncePerPass) {
  TrainerState state;
  state.rng.seed(3);
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<int> seen(5, 0);
    for (int i = 0; i < 5; ++i) seen[NextTrainView(5, &state)]++;
    for (int c : seen) EXPECT_EQ(c, 1);
  }
}

TEST(TrainerTest, TrainingRaisesHeldOutPsnr) {
  const SyntheticScene s = MakeSyntheticScene();
  TrainerState state;
  state.Initialise(InitFromModel(s), 0);
  const splat::RasterOptions raster;
  const double before = EvaluateView(state.gaussians, s.cameras[0], s.images[0], raster).psnr;
  TrainOptions o = ShortSchedule(400);
  o.densify.grad_threshold = 2e-4;
  o.densify_from = 100;
  o.densify_interval = 50;
  o.opacity_reset_interval = 0;
  o.sh_degree_interval = 100;
  Train(o, s, 400, &state);
  const double after = EvaluateView(state.gaussians, s.cameras[0], s.images[0], raster).psnr;
  RecordProperty("psnr_before", std::to_string(before));
  RecordProperty("psnr_after", std::to_string(after));
  std::printf("held-out PSNR %.2f -> %.2f dB, %zu Gaussians\n", before, after, state.gaussians.size());
  EXPECT_GT(after, before + 5.0);
  EXPECT_GT(after, 24.0);
  EXPECT_EQ(state.gaussians.sh_degree, 3);
}

TEST(TrainerTest, NonFiniteLossNamesTheStep) {
  const SyntheticScene s = MakeSyntheticScene(4, 20, 24, 18);
  TrainerState state;
  state.Initialise(InitFromModel(s), 0);
  TrainScratch scratch;
  const TrainOptions o = ShortSchedule(10);
  TrainStep(o, 1.0, s.cameras[1], s.images[1], &state, &scratch);
  fitting::ViewImage bad = s.images[1];
  bad.rgb[5] = std::nanf("");
  const std::vector<float> means = state.gaussians.means;
  try {
    TrainStep(o, 1.0, s.cameras[1], bad, &state, &scratch);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("step 2"), std::string::npos) << e.what();
  }
  EXPECT_EQ(state.step, 1);
  EXPECT_EQ(state.gaussians.means, means);
}

TEST(TrainerTest, AllFiniteFindsNanAndInfAnywhere) {
  std::vector<float> v(1 << 20, 1.0f);
  v[7] = -3e38f;
  v[12345] = 1e-42f;  // subnormal: finite
  EXPECT_TRUE(AllFinite(v));
  EXPECT_TRUE(AllFinite({}));
  for (size_t at : {size_t(0), size_t(70000), v.size() - 1}) {
    for (float bad : {std::nanf(""), INFINITY, -INFINITY}) {
      std::vector<float> w = v;
      w[at] = bad;
      EXPECT_FALSE(AllFinite(w)) << at << " " << bad;
    }
  }
}

TEST(CheckpointTest, RejectsCorruptData) {
  std::stringstream empty;
  EXPECT_THROW(ReadCheckpoint(empty, "x"), InputError);
  const SyntheticScene s = MakeSyntheticScene(4, 10, 24, 18);
  TrainerState state;
  state.Initialise(InitFromModel(s), 0);
  std::stringstream buffer;
  WriteCheckpoint(state, nlohmann::json::object(), buffer);
  const std::string bytes = buffer.str();
  std::stringstream truncated(bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(ReadCheckpoint(truncated, "x"), InputError);
  // A count larger than the bytes left is refused before anything is allocated.
  std::string huge = bytes;
  const uint64_t count = uint64_t{1} << 33;
  std::memcpy(&huge[8 + 4 + 8 + 4 + 8], &count, sizeof(count));  // the means' array count
  std::stringstream huge_in(huge);
  EXPECT_THROW(ReadCheckpoint(huge_in, "x"), InputError);
  // Non-finite values are refused naming the array and the index.
  for (float bad : {std::nanf(""), INFINITY}) {
    TrainerState damaged = state;
    damaged.gaussians.log_scales[5] = bad;
    std::stringstream out;
    WriteCheckpoint(damaged, nlohmann::json::object(), out);
    try {
      ReadCheckpoint(out, "state.bin");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("state.bin: log_scales[5] is"), std::string::npos) << e.what();
    }
  }
}

TEST(InitTest, KnnScalesAndInitialValues) {
  // Points on a line 1 apart: the 3 nearest of an end point are at 1, 2, 3.
  const std::vector<float> xyz = {0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0, 4, 0, 0};
  const std::vector<float> d2 = MeanSquaredKnnDistance(xyz, 3);
  EXPECT_NEAR(d2[0], (1 + 4 + 9) / 3.0, 1e-5);
  EXPECT_NEAR(d2[2], (1 + 1 + 4) / 3.0, 1e-5);
  const std::vector<float> rgb(15, 0.5f);
  const splat::GaussianSet g = GaussiansFromPoints(xyz, rgb, InitOptions{});
  EXPECT_NEAR(std::exp(g.log_scales[0]), std::sqrt(14.0 / 3), 1e-5);
  EXPECT_EQ(g.log_scales[0], g.log_scales[2]);
  EXPECT_NEAR(1 / (1 + std::exp(-g.logit_opacities[0])), 0.1, 1e-6);
  EXPECT_EQ(g.rotations[0], 1.0f);
  EXPECT_NEAR(g.sh[0], 0.0f, 1e-6);  // grey -> DC 0
  EXPECT_EQ(g.sh_degree, 0);
}

TEST(InitTest, RandomCloudWhenTooFewPoints) {
  colmap::Reconstruction model;
  InitOptions o;
  o.random_points = 500;
  fitting::Rng rng(1);
  bool random = false;
  const splat::GaussianSet g = InitialGaussians(model, Eigen::Vector3d(1, 2, 3), 2.0, o, &rng, &random);
  EXPECT_TRUE(random);
  ASSERT_EQ(g.size(), 500u);
  for (size_t i = 0; i < g.size(); ++i) {
    EXPECT_LE(std::abs(g.means[i * 3] - 1.0f), 2.0f);
    EXPECT_LE(std::abs(g.means[i * 3 + 2] - 3.0f), 2.0f);
  }
}

}  // namespace
}  // namespace carf::gs_train
