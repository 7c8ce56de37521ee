// Resume equality: train 2N steps vs N + checkpoint + N, on the CPU.
//
// A CPU run is bit-reproducible for a fixed thread count: the rasterizer's
// backward sums per-Gaussian gradients over a fixed partition of the tiles
// that depends on the number of pool threads, not on scheduling. This
// executable pins the process-wide pool before it starts: one thread, or
// CARF_RESUME_TEST_THREADS (ctest runs it with 1 and with 2; docs/gs_train.md).
#include <cstdlib>
#include <sstream>

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/core/thread_pool.h"
#include "carf/gs_train/checkpoint_io.h"
#include "carf/gs_train/pretrain_stage.h"
#include "testing/test_util.h"
#include "training_fixture.h"
#include "workspace_fixture.h"

namespace {
const bool kPinnedThreads = [] {
  const char* threads = std::getenv("CARF_RESUME_TEST_THREADS");
  ::setenv("CARF_NUM_THREADS", threads && *threads ? threads : "1", 1);
  return true;
}();
}  // namespace

namespace carf::gs_train {
namespace {

namespace fs = std::filesystem;
using carf::testing::TempDir;
using namespace carf::gs_train::testing;

int PinnedThreads() {
  const char* threads = std::getenv("CARF_RESUME_TEST_THREADS");
  return threads && *threads ? std::atoi(threads) : 1;
}

TEST(TrainerTest, ResumeThroughCheckpointIsBitIdentical) {
  ASSERT_EQ(ThreadPool::Global().num_threads(), PinnedThreads());
  const SyntheticScene s = MakeSyntheticScene(6, 40, 40, 30);
  const TrainOptions o = ShortSchedule(60);
  TrainerState straight;
  straight.Initialise(InitFromModel(s), 5);
  Train(o, s, 60, &straight);

  TrainerState first;
  first.Initialise(InitFromModel(s), 5);
  Train(o, s, 30, &first);
  std::stringstream buffer;
  WriteCheckpoint(first, nlohmann::json{{"k", 1}}, buffer);
  Checkpoint restored = ReadCheckpoint(buffer, "memory");
  EXPECT_EQ(restored.options["k"], 1);
  ExpectSameState(first, restored.state);
  Train(o, s, 60, &restored.state);
  ExpectSameState(straight, restored.state);
  EXPECT_NE(straight.gaussians.size(), 120u);  // densification happened
}

TEST(PretrainStageTest, InterruptAndResumeEqualsStraightRun) {
  TempDir tmp;
  const SyntheticScene s = MakeSyntheticScene(8, 40, 40, 30);
  const fs::path ws_a = MakeWorkspace(tmp / "a", s);
  const fs::path ws_b = MakeWorkspace(tmp / "b", s);
  RunPretrainStage(SmallRun(ws_a, 40));

  std::atomic<bool> stop{false};
  PretrainStageOptions first = SmallRun(ws_b, 40);
  first.stop_requested = &stop;
  first.on_step = [&](const StepReport& r, double) {
    if (r.step == 17) stop = true;
  };
  const PretrainStageResult interrupted = RunPretrainStage(first);
  EXPECT_TRUE(interrupted.interrupted);
  EXPECT_EQ(interrupted.final_step, 17);
  EXPECT_FALSE(fs::exists(ws_b / "gaussians/point_cloud.ply"));
  PretrainStageOptions second = SmallRun(ws_b, 40);
  second.resume = true;
  const PretrainStageResult resumed = RunPretrainStage(second);
  EXPECT_EQ(resumed.start_step, 17);
  EXPECT_EQ(resumed.final_step, 40);

  const Checkpoint a = ReadCheckpoint(ws_a / "gaussians/checkpoint/state.bin");
  const Checkpoint b = ReadCheckpoint(ws_b / "gaussians/checkpoint/state.bin");
  EXPECT_EQ(a.state.step, b.state.step);
  EXPECT_EQ(a.state.gaussians.means, b.state.gaussians.means);
  EXPECT_EQ(a.state.gaussians.sh, b.state.gaussians.sh);
  EXPECT_EQ(a.state.gaussians.logit_opacities, b.state.gaussians.logit_opacities);
  EXPECT_EQ(a.state.adam.groups[0].v, b.state.adam.groups[0].v);

  // log.csv: one row per logged step across the interruption, and the seconds
  // column keeps counting (training time over both runs).
  std::istringstream log(carf::ReadFile(ws_b / "gaussians/log.csv"));
  std::string line;
  std::getline(log, line);  // header
  int64_t last_step = 0;
  double last_seconds = -1;
  int rows = 0;
  while (std::getline(log, line)) {
    const int64_t step = std::stoll(line.substr(0, line.find(',')));
    const double seconds = std::stod(line.substr(line.rfind(',') + 1));
    EXPECT_GT(step, last_step) << line;
    EXPECT_GE(seconds, last_seconds) << line;
    last_step = step;
    last_seconds = seconds;
    ++rows;
  }
  EXPECT_EQ(last_step, 40);
  EXPECT_GE(rows, 4);

  // A resume with other flags is refused.
  PretrainStageOptions other = SmallRun(ws_b, 60);
  other.resume = true;
  other.pretrain.train.ssim_lambda = 0.5;
  EXPECT_THROW(RunPretrainStage(other), InputError);
}

}  // namespace
}  // namespace carf::gs_train
