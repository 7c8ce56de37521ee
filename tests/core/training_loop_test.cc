// The training stages' shared loop (core/training_loop.h): checkpoints every
// N steps short of the last, a stop request saves and ends the run, and the
// log a resume continues is read back without its header.
#include <gtest/gtest.h>

#include <atomic>
#include <vector>

#include "carf/core/files.h"
#include "carf/core/training_loop.h"
#include "testing/test_util.h"

namespace carf {
namespace {

TEST(TrainingLoopTest, ChecksStopBeforeEachStepAndCheckpointsEveryNShortOfTheEnd) {
  int64_t step = 2;  // a resumed run
  std::vector<int64_t> saved;
  std::atomic<bool> stop{false};
  const LoopControl control{10, 3, &stop};
  const bool done = RunTrainingLoop(
      control, [&] { return step; }, [&] { ++step; }, [&] { saved.push_back(step); });
  EXPECT_TRUE(done);
  EXPECT_EQ(step, 10);
  EXPECT_EQ(saved, (std::vector<int64_t>{3, 6, 9}));  // not at 10: the stage writes the end itself

  step = 0;
  saved.clear();
  const bool stopped = RunTrainingLoop(
      {10, 0, &stop}, [&] { return step; },
      [&] {
        if (++step == 4) stop = true;  // a Ctrl-C during step 4
      },
      [&] { saved.push_back(step); });
  EXPECT_FALSE(stopped);
  EXPECT_EQ(step, 4);  // step 5 never started
  EXPECT_EQ(saved, (std::vector<int64_t>{4}));
}

TEST(TrainingLoopTest, TheResumedLogHasNoHeaderAndItsLastSeconds) {
  testing::TempDir dir;
  EXPECT_TRUE(ResumeTrainingLog(dir / "missing.csv", "step,seconds\n").rows.empty());
  WriteFileAtomic(dir / "log.csv", "step,seconds\n10,1.5\n20,3.25\n");
  const TrainingLog log = ResumeTrainingLog(dir / "log.csv", "step,seconds\n");
  EXPECT_EQ(log.rows, "10,1.5\n20,3.25\n");
  EXPECT_DOUBLE_EQ(log.seconds_offset, 3.25);
}

}  // namespace
}  // namespace carf
