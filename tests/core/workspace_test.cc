#include "carf/core/workspace.h"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf {
namespace {

TEST(Workspace, CreateWritesManifestAndReopens) {
  testing::TempDir tmp;
  const fs::path root = tmp / "ws";
  {
    Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate);
    EXPECT_TRUE(fs::exists(root / "workspace.json"));
    StageRecord r;
    r.flags = {{"a", 1}};
    r.inputs = {{"images", "fnv1a64:0"}};
    r.results = {{"n", 3}};
    ws.RecordSuccess("sfm", r);
  }
  Workspace ws = Workspace::Open(root, Workspace::Mode::kReadOnly);
  const StageRecord r = ws.Stage("sfm");
  EXPECT_EQ(r.status, StageStatus::kDone);
  EXPECT_EQ(r.results["n"], 3);
  EXPECT_TRUE(ws.IsUpToDate("sfm", {{"images", "fnv1a64:0"}}, {{"a", 1}}));
  EXPECT_FALSE(ws.IsUpToDate("sfm", {{"images", "fnv1a64:1"}}, {{"a", 1}}));
  EXPECT_FALSE(ws.IsUpToDate("sfm", {{"images", "fnv1a64:0"}}, {{"a", 2}}));
  EXPECT_FALSE(ws.IsUpToDate("pretrain", {}, {}));
  // The reasons name the first difference.
  EXPECT_EQ(ws.WhyOutOfDate("sfm", {{"images", "fnv1a64:0"}}, {{"a", 1}}), "");
  EXPECT_EQ(ws.WhyOutOfDate("pretrain", {}, {}), "never run");
  EXPECT_EQ(ws.WhyOutOfDate("sfm", {{"images", "fnv1a64:0"}}, {{"a", 2}}), "flags changed: a (1 -> 2)");
  EXPECT_EQ(ws.WhyOutOfDate("sfm", {{"images", "fnv1a64:1"}}, {{"a", 1}}),
            "input changed: images (\"fnv1a64:0\" -> \"fnv1a64:1\")");
  EXPECT_EQ(ws.WhyOutOfDate("sfm", {{"images", "fnv1a64:0"}}, {{"a", 1}, {"b", true}}), "flags changed: b (new)");
  EXPECT_EQ(ws.WhyOutOfDate("sfm", nlohmann::json::object(), {{"a", 1}}), "input changed: images (gone)");
}

TEST(Workspace, FailureKeepsLastSuccess) {
  testing::TempDir tmp;
  Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);
  StageRecord r;
  r.results = {{"n", 1}};
  ws.RecordSuccess("sfm", r);
  ws.RecordFailure("sfm", "mapper failed");
  EXPECT_EQ(ws.Stage("sfm").status, StageStatus::kDone);
  EXPECT_EQ(ws.manifest()["stages"]["sfm"]["last_failure"]["message"], "mapper failed");
}

TEST(Workspace, RefusesNonEmptyForeignFolderAndMissingWorkspace) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp / "user" / "thesis.tex", "precious");
  EXPECT_THROW(Workspace::Open(tmp / "user", Workspace::Mode::kCreate), InputError);
  EXPECT_EQ(ReadFile(tmp / "user" / "thesis.tex"), "precious");
  EXPECT_THROW(Workspace::Open(tmp / "nothing", Workspace::Mode::kExisting), InputError);
  EXPECT_FALSE(fs::exists(tmp / "nothing"));
}

TEST(Workspace, CorruptManifestIsInputError) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp / "ws" / "workspace.json", "{ not json");
  EXPECT_THROW(Workspace::Open(tmp / "ws", Workspace::Mode::kExisting), InputError);
}

TEST(Workspace, SecondWriterIsRefusedWhileLocked) {
  testing::TempDir tmp;
  const fs::path root = tmp / "ws";
  Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate);
  // Another process (flock locks are per open file description, so a child
  // opening the file itself is a real second writer).
  const pid_t pid = fork();
  if (pid == 0) {
    try {
      Workspace other = Workspace::Open(root, Workspace::Mode::kExisting);
      _exit(0);  // should not get here
    } catch (const InputError& e) {
      _exit(std::string(e.what()).find("in use") != std::string::npos ? 3 : 4);
    } catch (...) {
      _exit(5);
    }
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 3);
  // Read-only access does not need the lock.
  EXPECT_NO_THROW(Workspace::Open(root, Workspace::Mode::kReadOnly));
}

// A writer killed with SIGKILL leaves its lock file behind but not the lock:
// the next writer takes the workspace over without --force.
TEST(Workspace, LockOfAKilledWriterIsTakenOver) {
  testing::TempDir tmp;
  const fs::path root = tmp / "ws";
  { Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate); }
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    Workspace held = Workspace::Open(root, Workspace::Mode::kExisting);
    const char c = 1;
    [[maybe_unused]] const ssize_t w = write(ready[1], &c, 1);
    for (;;) pause();  // holds the lock until killed
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  EXPECT_THROW(Workspace::Open(root, Workspace::Mode::kExisting), InputError);  // held
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(fs::exists(root / ".carf.lock"));  // the file stays; the lock does not
  EXPECT_NO_THROW(Workspace::Open(root, Workspace::Mode::kExisting));
  close(ready[0]);
  close(ready[1]);
}

TEST(Workspace, LockIsReleasedWhenHolderCloses) {
  testing::TempDir tmp;
  { Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate); }
  EXPECT_NO_THROW(Workspace::Open(tmp / "ws", Workspace::Mode::kExisting));
}

TEST(Workspace, StagingIsRemovedUnlessCommitted) {
  testing::TempDir tmp;
  Workspace ws = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);
  fs::path staged_dir;
  {
    auto staging = ws.MakeStaging("sfm");
    staged_dir = staging.dir();
    WriteFileAtomic(staging.Path("colmap/x.txt"), "x");
  }
  EXPECT_FALSE(fs::exists(staged_dir));
  EXPECT_FALSE(fs::exists(tmp / "ws" / "colmap"));
  {
    auto staging = ws.MakeStaging("sfm");
    WriteFileAtomic(staging.Path("colmap/x.txt"), "new");
    StageRecord record;
    record.flags = {{"v", 1}};
    ws.CommitStage(staging, {"colmap"}, "sfm", record);
  }
  EXPECT_EQ(ReadFile(tmp / "ws" / "colmap" / "x.txt"), "new");
  EXPECT_EQ(ws.Stage("sfm").flags, nlohmann::json({{"v", 1}}));
  EXPECT_FALSE(fs::exists(tmp / "ws" / ".commit.json"));
}

// A stage with two outputs (a folder and a file) committed with flags v.
void CommitTwoOutputs(Workspace& ws, const std::string& content, int v) {
  auto staging = ws.MakeStaging("sfm");
  WriteFileAtomic(staging.Path("colmap/x.txt"), content);
  WriteFileAtomic(staging.Path("queries.json"), content);
  StageRecord record;
  record.flags = {{"v", v}};
  ws.CommitStage(staging, {"colmap", "queries.json"}, "sfm", record);
}

// SIGKILL at every point of a commit (carf::KillPoint): the next open sees
// either the previous outputs and record or the new ones, never a mix, and
// no journal or staging folder is left. Killed before the journal, the new
// outputs are lost (they were never promised); after it, the next writer or
// reader finishes the commit.
TEST(WorkspaceCommit, KilledAnywhereLeavesTheOldOrTheNewStateNeverAMix) {
  struct Point {
    const char* kill_at;
    bool committed;  // the next open sees the new state
    bool reader;     // reopened read-only rather than for writing
  };
  const Point points[] = {{"workspace.open", false, false}, {"write.rename@2", false, false},
                          {"commit.journal", true, false},  {"commit.aside@1", true, false},
                          {"commit.moved@1", true, false},  {"commit.moved@1", true, true},
                          {"commit.aside@2", true, false},  {"commit.moved@2", true, false},
                          {"commit.recorded", true, false}};
  for (const Point& point : points) {
    SCOPED_TRACE(point.kill_at);
    testing::TempDir tmp;
    const fs::path root = tmp / "ws";
    {
      Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate);
      CommitTwoOutputs(ws, "old", 1);
    }
    const pid_t pid = fork();
    if (pid == 0) {
      setenv("CARF_KILL_AT", point.kill_at, 1);
      try {
        Workspace ws = Workspace::Open(root, Workspace::Mode::kExisting);
        CommitTwoOutputs(ws, "new", 2);
      } catch (...) {
      }
      _exit(0);  // the point was not reached
    }
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    const Workspace ws = Workspace::Open(root, point.reader ? Workspace::Mode::kReadOnly : Workspace::Mode::kExisting);
    const std::string want = point.committed ? "new" : "old";
    EXPECT_EQ(ReadFile(root / "colmap" / "x.txt"), want);
    EXPECT_EQ(ReadFile(root / "queries.json"), want);
    EXPECT_EQ(ws.Stage("sfm").flags, nlohmann::json({{"v", point.committed ? 2 : 1}}));
    EXPECT_EQ(ws.Stage("sfm").status, StageStatus::kDone);
    EXPECT_FALSE(fs::exists(root / ".commit.json"));
    if (!point.reader) EXPECT_FALSE(fs::exists(root / ".staging"));
  }
}

// A commit whose rename is refused (here: a file stands where a folder must
// go) fails with an error and keeps its journal and staged outputs; once
// the obstacle is gone, the next open finishes it.
TEST(WorkspaceCommit, AFailedRenameKeepsTheCommitForTheNextOpen) {
  testing::TempDir tmp;
  const fs::path root = tmp / "ws";
  {
    Workspace ws = Workspace::Open(root, Workspace::Mode::kCreate);
    WriteFileAtomic(root / "out", "in the way");
    auto staging = ws.MakeStaging("sfm");
    WriteFileAtomic(staging.Path("out/x.txt"), "new");
    StageRecord record;
    record.flags = {{"v", 3}};
    EXPECT_THROW(ws.CommitStage(staging, {"out/x.txt"}, "sfm", record), Error);
  }
  EXPECT_TRUE(fs::exists(root / ".commit.json"));
  fs::remove(root / "out");
  const Workspace ws = Workspace::Open(root, Workspace::Mode::kExisting);
  EXPECT_EQ(ReadFile(root / "out" / "x.txt"), "new");
  EXPECT_EQ(ws.Stage("sfm").flags, nlohmann::json({{"v", 3}}));
  EXPECT_FALSE(fs::exists(root / ".commit.json"));
}

}  // namespace
}  // namespace carf
