#include "carf/gs_train/pretrain_stage.h"

#include <atomic>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/workspace.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/splat/ply_io.h"
#include "synthetic_scene.h"
#include "workspace_fixture.h"
#include "testing/test_util.h"

namespace carf::gs_train {
namespace {

namespace fs = std::filesystem;
using carf::testing::TempDir;
using testing::MakeSyntheticScene;
using testing::SyntheticScene;
using testing::MakeWorkspace;
using testing::SmallRun;
using testing::WritePng;

TEST(PretrainStageTest, WritesOutputsAndStageRecord) {
  TempDir tmp;
  const SyntheticScene s = MakeSyntheticScene(8, 40, 40, 30);
  const fs::path ws = MakeWorkspace(tmp / "ws", s);
  const PretrainStageResult r = RunPretrainStage(SmallRun(ws, 40));
  EXPECT_FALSE(r.interrupted);
  EXPECT_EQ(r.final_step, 40);
  EXPECT_EQ(r.num_train_views, 6u);
  EXPECT_EQ(r.num_test_views, 2u);  // view_00 and view_04
  ASSERT_EQ(r.test_metrics.size(), 2u);
  EXPECT_EQ(r.test_metrics[0].name, "view_00.png");
  const splat::GaussianSet g = splat::ReadGaussiansPly(ws / "gaussians/point_cloud.ply");
  EXPECT_EQ(g.size(), r.num_gaussians);
  const nlohmann::json metrics = nlohmann::json::parse(std::ifstream(ws / "gaussians/metrics.json"));
  EXPECT_EQ(metrics["final"]["views"].size(), 2u);
  EXPECT_EQ(metrics["evaluations"].size(), 2u);  // step 20 and the end
  EXPECT_TRUE(metrics["lpips"].is_null());
  EXPECT_TRUE(fs::is_regular_file(ws / "gaussians/renders/view_04.png"));
  EXPECT_TRUE(fs::is_regular_file(ws / "gaussians/log.csv"));
  EXPECT_TRUE(fs::is_regular_file(ws / "gaussians/checkpoint/state.bin"));
  const Workspace opened = Workspace::Open(ws, Workspace::Mode::kReadOnly);
  EXPECT_EQ(opened.Stage(kPretrainStageName).status, StageStatus::kDone);
  // A second run with the same inputs and flags is skipped.
  EXPECT_TRUE(RunPretrainStage(SmallRun(ws, 40)).skipped_up_to_date);
}

TEST(PretrainStageTest, BadInputsAreRefusedBeforeWriting) {
  TempDir tmp;
  const SyntheticScene s = MakeSyntheticScene(4, 10, 24, 18);
  {
    const fs::path ws = MakeWorkspace(tmp / "no_model", s, /*write_model=*/false);
    EXPECT_THROW(RunPretrainStage(SmallRun(ws, 5)), InputError);
    EXPECT_FALSE(fs::exists(ws / "gaussians"));
  }
  {
    const fs::path ws = MakeWorkspace(tmp / "missing", s);
    fs::remove(ws / "colmap/undistorted/images/view_02.png");
    try {
      RunPretrainStage(SmallRun(ws, 5));
      FAIL();
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("view_02.png"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(ws / "gaussians"));
  }
  {
    const fs::path ws = MakeWorkspace(tmp / "size", s);
    fitting::ViewImage small;
    small.width = 12;
    small.height = 9;
    small.rgb.assign(3 * 12 * 9, 0.5f);
    WritePng(ws / "colmap/undistorted/images/view_01.png", small);
    try {
      RunPretrainStage(SmallRun(ws, 5));
      FAIL();
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("12x9"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(ws / "gaussians"));
  }
  {
    const fs::path ws = MakeWorkspace(tmp / "resume", s);
    PretrainStageOptions o = SmallRun(ws, 5);
    o.resume = true;
    EXPECT_THROW(RunPretrainStage(o), InputError);  // no checkpoint
  }
}

TEST(PretrainStageTest, ViewSetScalesCamerasAndBoundsItsCache) {
  TempDir tmp;
  const SyntheticScene s = MakeSyntheticScene(6, 10, 40, 30);
  const fs::path ws = MakeWorkspace(tmp / "ws", s);
  fitting::ViewLoadOptions o;
  o.downscale = 2.0;
  o.max_cached_images = 2;
  o.test_every = 0;
  const fitting::ViewSet views = fitting::ViewSet::Load(ws / "colmap/undistorted/images", ws / "colmap/undistorted/sparse", o);
  ASSERT_EQ(views.views().size(), 6u);
  EXPECT_TRUE(views.TestIndices().empty());
  EXPECT_EQ(views.views()[0].camera.width, 20);
  EXPECT_EQ(views.views()[0].camera.height, 15);
  EXPECT_DOUBLE_EQ(views.views()[0].camera.fx, 20.0);
  EXPECT_DOUBLE_EQ(views.views()[0].camera.cx, 10.0);
  for (size_t i = 0; i < 6; ++i) {
    const auto img = views.Image(i);
    EXPECT_EQ(img->width, 20);
    EXPECT_EQ(img->rgb.size(), 3u * 20 * 15);
  }
  EXPECT_EQ(views.num_cached(), 2u);
  fitting::ViewLoadOptions capped;
  capped.max_side = 16;
  const fitting::ViewSet small = fitting::ViewSet::Load(ws / "colmap/undistorted/images", ws / "colmap/undistorted/sparse", capped);
  EXPECT_EQ(small.views()[0].camera.width, 16);
  EXPECT_EQ(small.views()[0].camera.height, 12);
}

TEST(PretrainAppTest, BadWorkspaceExitsWithTwo) {
  TempDir tmp;
  const SyntheticScene s = MakeSyntheticScene(4, 10, 24, 18);
  const fs::path ws = MakeWorkspace(tmp / "ws", s, /*write_model=*/false);
  const auto r = carf::testing::RunCommand((carf::testing::BinDir() / "carf_pretrain").string() + " -w " +
                                           carf::testing::Quote(ws) + " --device cpu --quick");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("sparse model"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace carf::gs_train
