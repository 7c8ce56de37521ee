// The Slurm executor and carf_batch on a one-node cluster on this machine
// (scripts/slurm_local.sh): two small carf_synth scenes run through Slurm end
// in the same fields as a local run; the jobs ran in their chain's order with
// GPUs only for training; a job cancelled with scancel stops its dependants
// and a rerun submits only what is not done; a failed job's summary names
// its log; a workspace the nodes cannot see is refused before any stage is
// submitted. Without Slurm installed these skip; the checks that need no
// cluster (a bad scenes table, no sbatch) run everywhere.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <map>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf::testing {
namespace {

namespace fs = std::filesystem;

bool HaveSlurm() {
  for (const char* tool : {"sbatch", "squeue", "scontrol", "scancel", "slurmctld", "slurmd", "munged"}) {
    if (RunCommand(std::string("PATH=$PATH:/usr/sbin command -v ") + tool).exit_code != 0) return false;
  }
  return ::geteuid() == 0;
}

const char* kStageArgs = " --stage-args 'pretrain=--steps 200 --max-gaussians 4000' --stage-args 'train=--steps 40 --checkpoint-every 10'";

// One scenes-table row of carf_synth scene `scene` into workspace `ws`.
std::string Row(const fs::path& scene, const fs::path& ws) {
  return (scene / "images").string() + "\t" + (scene / "queries.txt").string() + "\t" + ws.string() + "\t" +
         (scene / "masks").string() + "\t" + (scene / "ground_truth").string() + "\t" +
         (scene / "ground_truth/test_views.txt").string() + "\n";
}

void WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  WriteFileAtomic(path, text);
}

// An uncompressed 24-bit BMP of one grey: a photo without a single feature.
std::string GrayBmp(int w, int h) {
  const int row = (3 * w + 3) / 4 * 4;
  const uint32_t size = 54 + row * h;
  std::string b(size, '\0');
  auto put = [&](size_t at, uint32_t v, int n) {
    for (int i = 0; i < n; ++i) b[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
  };
  b[0] = 'B';
  b[1] = 'M';
  put(2, size, 4);
  put(10, 54, 4);
  put(14, 40, 4);
  put(18, w, 4);
  put(22, h, 4);
  put(26, 1, 2);
  put(28, 24, 2);
  put(34, row * h, 4);
  for (size_t i = 54; i < size; ++i) b[i] = static_cast<char>(128);
  return b;
}

std::string LastLine(const std::string& s) {
  std::istringstream in(s);
  std::string last;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) last = line;
  }
  return last;
}

struct SubmittedJob {
  std::string stage, id;
  std::vector<std::string> after;
  int gpus = 0;
};

std::vector<SubmittedJob> Jobs(const fs::path& ws) {
  std::vector<SubmittedJob> jobs;
  const nlohmann::json doc = nlohmann::json::parse(ReadFile(ws / "slurm/jobs.json"));
  for (const auto& j : doc["jobs"]) {
    jobs.push_back({j["stage"], j["job_id"], j["after"].get<std::vector<std::string>>(), j["gpus"]});
  }
  return jobs;
}

// scontrol's fields of one job ("JobState" -> "COMPLETED", ...).
std::map<std::string, std::string> JobFields(const std::string& id) {
  std::map<std::string, std::string> fields;
  std::istringstream in(RunCommand("scontrol show job -o " + id).output);
  for (std::string word; in >> word;) {
    const size_t eq = word.find('=');
    if (eq != std::string::npos) fields[word.substr(0, eq)] = word.substr(eq + 1);
  }
  return fields;
}

class SlurmTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (BinDir().empty() || !HaveSlurm()) return;
    dir_ = new TempDir();
    cluster_ = dir_->path() / "cluster";
    // A port of its own: another cluster (a developer's) may be running.
    const std::string env = "CARF_SLURM_DIR=" + Quote(cluster_) + " CARF_SLURM_PORT=" + std::to_string(17000 + 2 * (::getpid() % 900));
    stop_ = env + " bash " + Quote(SourceDir() / "scripts/slurm_local.sh") + " stop";
    const auto r = RunCommand(env + " bash " + Quote(SourceDir() / "scripts/slurm_local.sh") + " start");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    ::setenv("SLURM_CONF", (cluster_ / "slurm.conf").c_str(), 1);
    ::setenv("CARF_SLURM_POLL_SECONDS", "0.3", 1);
    ::setenv("CARF_NUM_THREADS", "1", 1);  // the same threads in every job and every local stage: equal results
    for (const auto& [name, seed] : {std::pair{"A", 3}, {"B", 4}}) {
      const auto s = RunCommand(Quote(BinDir() / "carf_synth") + " -q --seed " + std::to_string(seed) +
                                " --views 24 --width 200 --height 150 --objects 3 --out " + Quote(dir_->path() / name));
      ASSERT_EQ(s.exit_code, 0) << s.output;
    }
  }
  static void TearDownTestSuite() {
    if (!stop_.empty()) RunCommand(stop_);
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
    if (!HaveSlurm()) GTEST_SKIP() << "Slurm is not installed here (apt-get install slurm-wlm munge)";
  }
  static fs::path Dir() { return dir_->path(); }
  static std::string Batch(const fs::path& table, const std::string& extra) {
    return Quote(BinDir() / "carf_batch") + " " + Quote(table) + " -q --single-camera" + kStageArgs + " " + extra;
  }
  static std::string Pipeline(const fs::path& scene, const fs::path& ws, const std::string& extra) {
    return Quote(BinDir() / "carf_pipeline") + " " + Quote(scene / "images") + " " + Quote(scene / "queries.txt") +
           " -q --single-camera --workspace " + Quote(ws) + " --masks " + Quote(scene / "masks") + " --ground-truth " +
           Quote(scene / "ground_truth") + " --test-views " + Quote(scene / "ground_truth/test_views.txt") + kStageArgs + " " +
           extra;
  }
  static TempDir* dir_;
  static fs::path cluster_;
  static std::string stop_;
};

TempDir* SlurmTest::dir_ = nullptr;
fs::path SlurmTest::cluster_;
std::string SlurmTest::stop_;

TEST_F(SlurmTest, BatchEqualsALocalRunInChainOrderAndResubmitsWhatWasCancelled) {
  // SfM once per scene (COLMAP's own threads make it differ run to run),
  // copied into both the local and the Slurm workspaces.
  WriteFile(Dir() / "base.tsv", Row(Dir() / "A", Dir() / "base/ws_A") + Row(Dir() / "B", Dir() / "base/ws_B"));
  auto r = RunCommand(Batch(Dir() / "base.tsv", "--to sfm --max-parallel 2"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::create_directories(Dir() / "local");
  fs::create_directories(Dir() / "slurm");
  for (const char* s : {"ws_A", "ws_B"}) {
    fs::copy(Dir() / "base" / s, Dir() / "local" / s, fs::copy_options::recursive);
    fs::copy(Dir() / "base" / s, Dir() / "slurm" / s, fs::copy_options::recursive);
  }
  WriteFile(Dir() / "local.tsv", Row(Dir() / "A", Dir() / "local/ws_A") + Row(Dir() / "B", Dir() / "local/ws_B"));
  WriteFile(Dir() / "slurm.tsv", Row(Dir() / "A", Dir() / "slurm/ws_A") + Row(Dir() / "B", Dir() / "slurm/ws_B"));
  r = RunCommand(Batch(Dir() / "local.tsv", "--max-parallel 2"));
  ASSERT_EQ(r.exit_code, 0) << r.output;

  // Scene B's chain, submitted without --wait; its training job cancelled
  // as soon as it runs.
  const fs::path ws_b = Dir() / "slurm/ws_B";
  r = RunCommand(Pipeline(Dir() / "B", ws_b, "--executor slurm"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("jobs submitted"), std::string::npos) << r.output;
  const std::vector<SubmittedJob> first = Jobs(ws_b);
  ASSERT_EQ(first.size(), 6u) << "sfm was done, the other six stages submitted";
  EXPECT_EQ(first[0].stage, "pretrain");
  // While the chain is queued, another submission is refused.
  const auto again = RunCommand(Pipeline(Dir() / "B", ws_b, "--executor slurm"));
  EXPECT_EQ(again.exit_code, 2) << again.output;
  EXPECT_NE(LastLine(again.output).find("still queued or running"), std::string::npos) << again.output;
  std::string train_id;
  for (const SubmittedJob& j : first) {
    if (j.stage == "train") train_id = j.id;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (JobFields(train_id)["JobState"] == "PENDING" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(JobFields(train_id)["JobState"], "RUNNING") << "train finished before it could be cancelled";
  RunCommand("scancel " + train_id);
  while (JobFields(first.back().id)["JobState"] == "PENDING" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));
  EXPECT_EQ(JobFields(train_id)["JobState"], "CANCELLED");
  for (const SubmittedJob& j : first) {
    if (j.stage == "render" || j.stage == "eval") {
      EXPECT_EQ(JobFields(j.id)["JobState"], "CANCELLED") << j.stage << ": the dependants of a cancelled job do not run";
    }
  }
  EXPECT_FALSE(fs::exists(ws_b / "field/field.safetensors")) << "the cancelled training left no field";

  // The batch through Slurm: A from its SfM on, B from its training on.
  r = RunCommand(Batch(Dir() / "slurm.tsv", "--executor slurm --wait --slurm-opt --time=30 --gpus-per-stage 1"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<SubmittedJob> resubmitted = Jobs(ws_b);
  ASSERT_EQ(resubmitted.size(), 3u) << ReadFile(ws_b / "slurm/jobs.json");
  EXPECT_EQ(resubmitted[0].stage, "train");
  EXPECT_EQ(resubmitted[1].stage, "render");
  EXPECT_EQ(resubmitted[2].stage, "eval");

  // Scene A's jobs: a chain in plan order, each started after the one before
  // it ended, with a GPU for the trainings only.
  const std::vector<SubmittedJob> a = Jobs(Dir() / "slurm/ws_A");
  ASSERT_EQ(a.size(), 6u);
  for (size_t i = 0; i < a.size(); ++i) {
    const auto f = JobFields(a[i].id);
    EXPECT_EQ(f.at("JobState"), "COMPLETED") << a[i].stage;
    const bool trains = a[i].stage == "pretrain" || a[i].stage == "train";
    EXPECT_EQ(f.count("TresPerNode") && f.at("TresPerNode").find("gpu:1") != std::string::npos, trains) << a[i].stage;
    if (i == 0) continue;
    EXPECT_EQ(a[i].after, std::vector<std::string>{a[i - 1].stage});
    EXPECT_GE(f.at("StartTime"), JobFields(a[i - 1].id).at("EndTime")) << a[i].stage << " started before " << a[i - 1].stage << " ended";
  }

  // The same fields, renders and scores as the local run.
  const auto local = nlohmann::json::parse(ReadFile(Dir() / "local_summary.json"));
  const auto slurm = nlohmann::json::parse(ReadFile(Dir() / "slurm_summary.json"));
  ASSERT_EQ(slurm["scenes"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const std::string name = slurm["scenes"][i]["scene"];
    for (const auto& [stage, status] : slurm["scenes"][i]["stages"].items()) EXPECT_EQ(status, "done") << name << " " << stage;
    ASSERT_TRUE(slurm["scenes"][i]["test_miou"].is_number()) << slurm.dump(2);
    EXPECT_EQ(slurm["scenes"][i]["test_miou"], local["scenes"][i]["test_miou"]) << name;
    EXPECT_TRUE(ReadFile(Dir() / "local" / name / "field/field.safetensors") ==
                ReadFile(Dir() / "slurm" / name / "field/field.safetensors"))
        << name << ": the field differs from the local run's";
    EXPECT_EQ(ReadFile(Dir() / "local" / name / "renders/index.csv"), ReadFile(Dir() / "slurm" / name / "renders/index.csv")) << name;
  }
  EXPECT_NE(r.output.find("scene  exit  sfm"), std::string::npos) << r.output;  // the table of all scenes
}

TEST_F(SlurmTest, AFailedJobStopsTheChainAndTheSummaryNamesItsLog) {
  // Three blank photos: SfM runs as a job and fails (no features to match).
  const fs::path scene = Dir() / "blank";
  for (const char* v : {"a.bmp", "b.bmp", "c.bmp"}) WriteFile(scene / "images" / v, GrayBmp(64, 48));
  fs::copy_file(Dir() / "A/queries.txt", scene / "queries.txt");
  const auto r = RunCommand(Quote(BinDir() / "carf_pipeline") + " " + Quote(scene / "images") + " " + Quote(scene / "queries.txt") +
                            " -q --workspace " + Quote(Dir() / "ws_two") + " --masks " + Quote(Dir() / "A/masks") +
                            " --executor slurm --wait");
  EXPECT_NE(r.exit_code, 0) << r.output;
  const std::string last = LastLine(r.output);
  EXPECT_NE(last.find("stage sfm"), std::string::npos) << r.output;
  EXPECT_NE(last.find((Dir() / "ws_two/slurm/sfm-").string()), std::string::npos) << "names the log\n" << r.output;
  EXPECT_NE(r.output.find("not run: a job it needs failed"), std::string::npos) << r.output;
  const std::vector<SubmittedJob> jobs = Jobs(Dir() / "ws_two");
  ASSERT_GE(jobs.size(), 2u);
  EXPECT_EQ(JobFields(jobs[1].id)["JobState"], "CANCELLED");
}

TEST_F(SlurmTest, AWorkspaceTheNodesCannotSeeIsRefusedBeforeAnyStageIsSubmitted) {
  if (!fs::exists(cluster_ / "unshared.ok")) GTEST_SKIP() << "no mount namespace for the node here (unshare -m)";
  const fs::path ws = cluster_ / "unshared/ws";
  const auto r = RunCommand(Pipeline(Dir() / "A", ws, "--executor slurm"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(LastLine(r.output).find("is not visible from the cluster's nodes"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(ws / "slurm/jobs.json")) << "nothing submitted";
}

// ---- without a cluster ------------------------------------------------------

class BatchInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
    const auto s = RunCommand(Quote(BinDir() / "carf_synth") + " -q --seed 1 --views 4 --width 64 --height 48 --objects 2 --out " +
                              Quote(dir_.path() / "s"));
    ASSERT_EQ(s.exit_code, 0) << s.output;
  }
  TempDir dir_;
};

TEST_F(BatchInputTest, ABadRowIsOneLineNamingItAndExitTwo) {
  const fs::path s = dir_.path() / "s";
  const std::string good = (s / "images").string() + "\t" + (s / "queries.txt").string() + "\t" + (dir_.path() / "ws1").string() + "\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"# scenes\n" + good + (s / "images").string() + "\t" + (s / "queries.txt").string() + "\n", "t.tsv:3: expected images"},
      {good + (dir_.path() / "none").string() + "\tq.txt\tws2\n", "t.tsv:2: "},
      {good + (s / "images").string() + "\t" + (s / "queries.txt").string() + "\t" + (dir_.path() / "other/ws1").string() + "\n",
       "t.tsv:2: workspace"},
      {"", "no scenes"},
  };
  for (const auto& [table, expected] : cases) {
    WriteFile(dir_.path() / "t.tsv", table);
    const auto r = RunCommand(Quote(BinDir() / "carf_batch") + " " + Quote(dir_.path() / "t.tsv"));
    EXPECT_EQ(r.exit_code, 2) << table << r.output;
    EXPECT_NE(LastLine(r.output).find(expected), std::string::npos) << table << r.output;
    EXPECT_EQ(LastLine(r.output).rfind("carf_batch: error: ", 0), 0u) << r.output;
    EXPECT_FALSE(fs::exists(dir_.path() / "ws1")) << "nothing ran";
  }
}

TEST_F(BatchInputTest, NoSbatchIsOneLineAndExitTwo) {
  const fs::path s = dir_.path() / "s";
  WriteFile(dir_.path() / "t.tsv", (s / "images").string() + "\t" + (s / "queries.txt").string() + "\t" + (dir_.path() / "ws").string() + "\n");
  for (const std::string& cmd :
       {Quote(BinDir() / "carf_batch") + " " + Quote(dir_.path() / "t.tsv") + " --executor slurm",
        Quote(BinDir() / "carf_pipeline") + " " + Quote(s / "images") + " " + Quote(s / "queries.txt") + " --workspace " +
            Quote(dir_.path() / "ws") + " --executor slurm"}) {
    const auto r = RunCommand("PATH=" + Quote(dir_.path()) + " " + cmd);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(LastLine(r.output).find("sbatch not found on PATH"), std::string::npos) << r.output;
  }
  EXPECT_FALSE(fs::exists(dir_.path() / "ws")) << "nothing was created";
}

}  // namespace
}  // namespace carf::testing
