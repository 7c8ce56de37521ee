#include "carf/core/progress.h"

#include <gtest/gtest.h>

namespace carf {
namespace {

TEST(Progress, FormatsPercentCountRateAndEta) {
  ProgressSnapshot s;
  s.label = "features";
  s.done = 5;
  s.total = 10;
  s.elapsed_s = 2.0;  // 2.5 it/s -> 2 s left
  s.status = "loss 0.5";
  const std::string line = FormatProgressLine(s, 10);
  EXPECT_EQ(line, "features  50% [#####     ] 5/10 2.50 it/s ETA 0:02  loss 0.5");
}

TEST(Progress, UnknownTotalShowsCountAndElapsed) {
  ProgressSnapshot s;
  s.label = "matching";
  s.done = 30;
  s.total = 0;
  s.elapsed_s = 3.0;
  EXPECT_EQ(FormatProgressLine(s, 10), "matching 30 10 it/s 0:03");
}

TEST(Progress, DurationFormat) {
  EXPECT_EQ(FormatDuration(0), "0:00");
  EXPECT_EQ(FormatDuration(61), "1:01");
  EXPECT_EQ(FormatDuration(3723), "1:02:03");
  EXPECT_EQ(FormatDuration(-1), "--:--");
}

TEST(Progress, QuietBarCountsWithoutDrawing) {
  testing::internal::CaptureStdout();
  {
    ProgressBar bar("x", 100, /*draw=*/false);
    for (int i = 0; i < 100; ++i) bar.Advance();
    EXPECT_EQ(bar.Snapshot().done, 100);
    EXPECT_FALSE(bar.draws());
  }
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
}

TEST(Progress, DrawingBarEndsWithNewline) {
  testing::internal::CaptureStdout();
  {
    ProgressBar bar("x", 2, /*draw=*/true);
    bar.Advance(2);
    bar.Finish();
  }
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("2/2"), std::string::npos);
  EXPECT_EQ(out.back(), '\n');
}

}  // namespace
}  // namespace carf
