#include "carf/core/stage.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf {
namespace {

using nlohmann::json;

TEST(StageRun, CommitSwapsTheStagedOutputInWithItsRecordAndTheNextRunSkips) {
  testing::TempDir tmp;
  Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);
  const json inputs = {{"model", "fnv1a64:1"}}, flags = {{"k", 2}};
  {
    StageRun run(ws, "pairs");
    EXPECT_FALSE(run.UpToDate(inputs, flags, ws.Path("pairs/pairs.tsv"), false, false));
    WriteFileAtomic(run.Staged("pairs/pairs.tsv"), "a\tb\n");
    EXPECT_FALSE(fs::exists(ws.Path("pairs/pairs.tsv")));  // nothing in place before the commit
    const double seconds = run.Commit({"pairs"}, flags, inputs, {{"num_pairs", 1}});
    EXPECT_GE(seconds, 0.0);
    EXPECT_DOUBLE_EQ(ws.Stage("pairs").seconds, seconds);
  }
  EXPECT_EQ(ReadFile(ws.Path("pairs/pairs.tsv")), "a\tb\n");
  const StageRecord r = ws.Stage("pairs");
  EXPECT_EQ(r.status, StageStatus::kDone);
  EXPECT_EQ(r.flags, flags);
  EXPECT_EQ(r.inputs, inputs);
  EXPECT_EQ(r.results["num_pairs"], 1);
  StageRun again(ws, "pairs");
  EXPECT_TRUE(again.UpToDate(inputs, flags, ws.Path("pairs/pairs.tsv"), false, false));
  EXPECT_FALSE(again.UpToDate(inputs, flags, ws.Path("pairs/pairs.tsv"), /*forced=*/true, false));
  EXPECT_FALSE(again.UpToDate(inputs, {{"k", 3}}, ws.Path("pairs/pairs.tsv"), false, false));
}

TEST(StageRun, AnAbandonedRunLeavesNeitherOutputsNorRecordNorScratch) {
  testing::TempDir tmp;
  Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);
  fs::path staged;
  {
    StageRun run(ws, "pairs");
    staged = run.Staged("pairs/pairs.tsv");
    WriteFileAtomic(staged, "half");
  }
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_FALSE(fs::exists(ws.Path("pairs")));
  EXPECT_EQ(ws.Stage("pairs").status, StageStatus::kNone);
}

TEST(RecordingFailure, RecordsAFailureButNotBadInputNorACheckReport) {
  testing::TempDir tmp;
  Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);
  EXPECT_EQ(RecordingFailure(ws, "train", [] { return 7; }), 7);
  EXPECT_THROW(RecordingFailure(ws, "train", []() -> int { ThrowInput("--steps must be at least 1"); }), InputError);
  EXPECT_THROW(RecordingFailure(ws, "train", []() -> int { ReportStageCheck(true, "train", false, "never run"); }),
               StageCheckOutcome);
  EXPECT_FALSE(ws.manifest()["stages"].contains("train"));  // no record at all
  try {
    RecordingFailure(ws, "train", []() -> int { ThrowError("disk full"); });
    FAIL() << "the error must propagate";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "disk full");  // unchanged
  }
  EXPECT_EQ(ws.manifest()["stages"]["train"]["last_failure"]["message"], "disk full");
  EXPECT_EQ(ws.Stage("train").status, StageStatus::kFailed);
}

TEST(RecordingFailure, AReadOnlyWorkspaceGetsNoRecordAndTheOriginalErrorSurvives) {
  testing::TempDir tmp;
  { Workspace::Open(tmp / "ws", Workspace::Mode::kCreate); }
  Workspace ro = Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly);
  try {
    RecordingFailure(ro, "eval", []() -> int { ThrowError("cannot read field"); });
    FAIL() << "the error must propagate";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "cannot read field");
  }
  EXPECT_FALSE(Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly).manifest()["stages"].contains("eval"));
}

}  // namespace
}  // namespace carf
