// carf_pipeline end to end on a small carf_synth scene (real SfM, short
// schedules): every artefact exists and the field learnt; a second run does
// nothing; one changed flag reruns exactly the stages downstream of it; a
// pipeline killed inside training, and again between training and the
// render stage, and rerun ends in the same field as an uninterrupted run;
// bad input is one line and exit 2 before any stage runs.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf::testing {
namespace {

namespace fs = std::filesystem;

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (BinDir().empty()) return;
    dir_ = new TempDir();
    const auto r = RunCommand(Quote(BinDir() / "carf_synth") + " -q --seed 3 --views 24 --width 200 --height 150 --objects 3 --out " +
                              Quote(dir_->path() / "scene"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  static void TearDownTestSuite() { delete dir_; }
  void SetUp() override {
    if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  }
  static fs::path Scene() { return dir_->path() / "scene"; }
  // The pipeline's command line on workspace `ws` with short schedules.
  static std::string Command(const fs::path& ws, const std::string& extra = "") {
    return Quote(BinDir() / "carf_pipeline") + " " + Quote(Scene() / "images") + " " + Quote(Scene() / "queries.txt") +
           " -q --single-camera --workspace " + Quote(ws) + " --ground-truth " + Quote(Scene() / "ground_truth") +
           " --test-views " + Quote(Scene() / "ground_truth/test_views.txt") +
           " --stage-args 'pretrain=--steps 600 --max-gaussians 8000' --stage-args 'train=--steps 120 --checkpoint-every 20' " +
           extra;
  }
  // Runs `command` (output into `log`) and kills it with SIGKILL as soon as
  // `ready()` holds, with every process working on `ws`.
  static void KillWhen(const std::string& command, const fs::path& ws, const fs::path& log, const std::function<bool()>& ready) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::execl("/bin/sh", "sh", "-c", (command + " > " + Quote(log) + " 2>&1").c_str(), nullptr);
      ::_exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
    while (!ready() && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ::kill(pid, SIGKILL);  // the shell; the pipeline and its stage die with their parents
    RunCommand("pkill -9 -f " + Quote(ws.string()) + " || true");
    int status = 0;
    ::waitpid(pid, &status, 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  static TempDir* dir_;
};

TempDir* PipelineTest::dir_ = nullptr;

TEST_F(PipelineTest, RunsEndToEndResumesAndRerunsOnlyWhatChanged) {
  const fs::path ws1 = dir_->path() / "ws1", ws2 = dir_->path() / "ws2";
  // Up to the pairs; the copy is what the interrupted run starts from.
  auto r = RunCommand(Command(ws1, "--to mine_pairs"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(ws1 / "field"));
  fs::copy(ws1, ws2, fs::copy_options::recursive);

  r = RunCommand(Command(ws1));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"gaussians/point_cloud.ply", "pairs/pairs.tsv", "masks/manifest.json", "field/field.safetensors",
                        "renders/index.csv", "eval/summary.json", "eval/report.html"}) {
    EXPECT_TRUE(fs::is_regular_file(ws1 / f)) << f;
  }
  EXPECT_NE(r.output.find("report: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("renders: "), std::string::npos) << r.output;
  // Every query on every test view (one header line).
  auto lines = [](const std::string& text) {
    std::istringstream in(text);
    int n = 0;
    for (std::string line; std::getline(in, line);) n += !line.empty() && line[0] != '#';
    return n;
  };
  const std::string index = ReadFile(ws1 / "renders/index.csv");
  EXPECT_EQ(lines(index), 1 + lines(ReadFile(Scene() / "queries.txt")) * lines(ReadFile(Scene() / "ground_truth/test_views.txt")))
      << index;
  const nlohmann::json summary = nlohmann::json::parse(ReadFile(ws1 / "eval/summary.json"));
  const double miou = summary["field"]["miou_queries"].get<double>();
  RecordProperty("test_miou", std::to_string(miou));
  EXPECT_GT(miou, 0.3) << "the field should have learnt the objects";
  const std::string field = ReadFile(ws1 / "field/field.safetensors");

  // A second run does nothing.
  r = RunCommand(Command(ws1));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* stage : {"sfm", "pretrain", "import_masks", "mine_pairs", "train", "render", "eval"}) {
    EXPECT_NE(r.output.find(std::string(stage) + std::string(14 - std::string(stage).size(), ' ') + " skip"), std::string::npos)
        << stage << "\n" << r.output;
  }
  EXPECT_EQ(r.output.find("== ["), std::string::npos) << r.output;

  // One changed training flag: training and what follows it, nothing before.
  r = RunCommand(Command(ws1, "--stage-args 'train=--seed 1' --dry-run"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("pretrain       skip"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("train          run        flags changed: training.seed (0 -> 1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("render         run        after train"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("eval           run        after train"), std::string::npos) << r.output;

  // Killed inside training (once a checkpoint exists), rerun and killed again
  // between training and the render stage, then rerun: the same field.
  const fs::path log1 = dir_->path() / "killed1.txt", log2 = dir_->path() / "killed2.txt";
  KillWhen(Command(ws2), ws2, log1, [&] { return fs::exists(ws2 / "field/checkpoint/state.bin"); });
  ASSERT_TRUE(fs::exists(ws2 / "field/checkpoint/state.bin"));
  EXPECT_FALSE(fs::exists(ws2 / "field/field.safetensors")) << "killed after training finished; the test proves nothing";
  // The second run is killed as soon as the pipeline moves on from training.
  KillWhen(Command(ws2), ws2, log2, [&] { return fs::exists(log2) && ReadFile(log2).find("] render: ") != std::string::npos; });
  const std::string resumed = ReadFile(log2);
  EXPECT_NE(resumed.find("train: 120 steps (from "), std::string::npos) << resumed;
  EXPECT_EQ(resumed.find("train: 120 steps (from 0)"), std::string::npos) << "trained afresh, not resumed\n" << resumed;
  EXPECT_TRUE(fs::exists(ws2 / "field/field.safetensors")) << resumed;
  EXPECT_FALSE(fs::exists(ws2 / "eval/summary.json")) << "killed after the last stage; the test proves nothing";
  r = RunCommand(Command(ws2));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("train          skip"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("eval           run"), std::string::npos) << r.output;
  EXPECT_EQ(ReadFile(ws2 / "field/field.safetensors"), field) << "the resumed field differs from the uninterrupted one";
  EXPECT_EQ(ReadFile(ws2 / "renders/index.csv"), index);
}

TEST_F(PipelineTest, BadInputIsOneLineAndExitTwo) {
  auto one_line = [](const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; };
  const std::string exe = Quote(BinDir() / "carf_pipeline");
  auto r = RunCommand(exe + " " + Quote(dir_->path() / "nowhere") + " " + Quote(Scene() / "queries.txt"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  r = RunCommand(exe + " " + Quote(Scene() / "images") + " " + Quote(dir_->path() / "none.txt"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  r = RunCommand(exe + " " + Quote(Scene() / "images") + " " + Quote(Scene() / "queries.txt") + " --from train --to sfm");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = RunCommand(exe + " " + Quote(Scene() / "images") + " " + Quote(Scene() / "queries.txt") + " --force nothing");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;

  // Found before any stage runs, in a workspace that does not exist yet: it stays so.
  const fs::path fresh = dir_->path() / "ws_fresh";
  auto refused = [&](const std::string& args, const std::string& says) {
    const auto rr = RunCommand(exe + " " + args + " -w " + Quote(fresh));
    EXPECT_EQ(rr.exit_code, 2) << args << "\n" << rr.output;
    EXPECT_TRUE(one_line(rr.output)) << rr.output;
    EXPECT_NE(rr.output.find(says), std::string::npos) << rr.output;
    EXPECT_FALSE(fs::exists(fresh)) << args;
  };
  fs::create_directories(dir_->path() / "empty/images");
  refused(Quote(dir_->path() / "empty/images") + " " + Quote(Scene() / "queries.txt"), "holds no images");
  WriteFileAtomic(dir_->path() / "empty_queries.txt", "# nothing here\n\n");
  refused(Quote(Scene() / "images") + " " + Quote(dir_->path() / "empty_queries.txt"), "no queries");
  WriteFileAtomic(dir_->path() / "two_columns_too_many.txt", "q0\ta\tb\tc\n");
  refused(Quote(Scene() / "images") + " " + Quote(dir_->path() / "two_columns_too_many.txt"), ":1: expected id<TAB>text");
  fs::create_directories(dir_->path() / "stray_masks/q_unknown");
  refused(Quote(Scene() / "images") + " " + Quote(Scene() / "queries.txt") + " --masks " + Quote(dir_->path() / "stray_masks"),
          "unknown query id 'q_unknown'");
  refused(Quote(Scene() / "images"), "give QUERIES_TXT");

  // No masks beside the photos: the plan stops before the field and says so.
  fs::create_directories(dir_->path() / "bare");
  fs::create_directory_symlink(Scene() / "images", dir_->path() / "bare/images");
  r = RunCommand(exe + " " + Quote(dir_->path() / "bare/images") + " " + Quote(Scene() / "queries.txt") + " --dry-run -w " +
                 Quote(dir_->path() / "ws_bare"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("sfm            run        never run (no workspace yet)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pretrain       run        after sfm"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("train          blocked    no pseudo masks"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_->path() / "ws_bare"));  // a plan writes nothing

  const fs::path ws1 = dir_->path() / "ws1";
  if (!fs::exists(ws1 / "workspace.json")) return;  // the end-to-end test did not run
  // A workspace made from other photos (here: all but one of them) is refused, not overwritten.
  fs::create_directories(dir_->path() / "other/images");
  for (const auto& e : fs::directory_iterator(Scene() / "images")) {
    if (e.path().filename() != "view_023.jpg") fs::create_symlink(e.path(), dir_->path() / "other/images" / e.path().filename());
  }
  const std::string manifest = ReadFile(ws1 / "workspace.json");
  r = RunCommand(exe + " " + Quote(dir_->path() / "other/images") + " " + Quote(Scene() / "queries.txt") +
                 " --single-camera -w " + Quote(ws1));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  EXPECT_NE(r.output.find("made from other images"), std::string::npos) << r.output;
  EXPECT_EQ(ReadFile(ws1 / "workspace.json"), manifest);
  // A malformed queries file over a finished workspace: its line, exit 2, before any stage is asked.
  WriteFileAtomic(dir_->path() / "bad_queries.txt", "q0\t\n");
  r = RunCommand(Command(ws1).replace(Command(ws1).find(Quote(Scene() / "queries.txt")), Quote(Scene() / "queries.txt").size(),
                                      Quote(dir_->path() / "bad_queries.txt")) + " --dry-run");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(one_line(r.output)) << r.output;
  EXPECT_NE(r.output.find("bad_queries.txt:1: query 'q0' has an empty text"), std::string::npos) << r.output;
  EXPECT_EQ(ReadFile(ws1 / "workspace.json"), manifest);
}

// Every executable names itself by its file name, however it was started
// (a flag error used to print the path it was started by for some of them).
TEST(ExecutablesTest, EveryOneNamesItselfTheSameWay) {
  if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  for (const char* exe : {"carf_sfm", "carf_pretrain", "carf_import_masks", "carf_mine_pairs", "carf_train", "carf_query",
                          "carf_eval", "carf_pipeline", "carf_synth", "carf_render", "carf_embed"}) {
    const auto r = RunCommand(Quote(BinDir() / exe) + " --no-such-flag");
    EXPECT_EQ(r.exit_code, 2) << exe << "\n" << r.output;
    EXPECT_EQ(r.output.rfind(std::string(exe) + ": error: ", 0), 0u) << r.output;
  }
}

}  // namespace
}  // namespace carf::testing
