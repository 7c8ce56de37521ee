// Every stage killed with SIGKILL (carf::KillPoint, CARF_KILL_AT) while it
// writes its outputs, right after its commit journal is written, and in the
// middle of swapping its outputs in; pretraining and training also right
// after a checkpoint. A finished workspace is rerun with one changed flag
// (the "new" run); after each kill the workspace holds either the previous
// outputs and record, or — once the journal exists — the new ones, finished
// by the next process that opens it; rerunning the same command without
// --force then ends exactly where an uninterrupted new run ends (a killed
// training resumes from its checkpoint).
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf::testing {
namespace {

namespace fs = std::filesystem;

struct StageCase {
  std::string stage;       // its record's name in workspace.json
  std::string command;     // the executable and its changed flag (the workspace is appended)
  std::string output;      // a file whose bytes the run determines, relative to the workspace ("": none)
  std::vector<std::string> points;  // where to kill it; "!" marks a point after the journal
};

class StageKillTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (BinDir().empty()) return;
    dir_ = new TempDir();
    auto r = RunCommand(Quote(BinDir() / "carf_synth") + " -q --seed 3 --views 16 --width 200 --height 150 --objects 2 --out " +
                        Quote(dir_->path() / "scene"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const fs::path scene = dir_->path() / "scene";
    r = RunCommand(Quote(BinDir() / "carf_pipeline") + " " + Quote(scene / "images") + " " + Quote(scene / "queries.txt") +
                   " -q --single-camera --workspace " + Quote(Base()) + " --ground-truth " + Quote(scene / "ground_truth") +
                   " --stage-args 'pretrain=--steps 150 --max-gaussians 3000' --stage-args 'train=--steps 24 --checkpoint-every 8'");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  static void TearDownTestSuite() { delete dir_; }
  void SetUp() override {
    if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  }
  static fs::path Base() { return dir_->path() / "base"; }
  static fs::path Scene() { return dir_->path() / "scene"; }
  static fs::path Fresh(const std::string& name) {
    const fs::path ws = dir_->path() / name;
    fs::remove_all(ws);
    fs::copy(Base(), ws, fs::copy_options::recursive);
    return ws;
  }
  static nlohmann::json Record(const fs::path& ws, const std::string& stage) {
    const nlohmann::json r = nlohmann::json::parse(ReadFile(ws / "workspace.json")).at("stages").at(stage);
    return {{"status", r.at("status")}, {"flags", r.at("flags")}, {"inputs", r.at("inputs")}};
  }
  static TempDir* dir_;
};

TempDir* StageKillTest::dir_ = nullptr;

TEST_F(StageKillTest, EveryStageKilledAnywhereKeepsOneValidStateAndTheRerunFinishesIt) {
  const std::string masks_source =
      nlohmann::json::parse(ReadFile(Base() / "masks/manifest.json"))["source"].get<std::string>();
  const std::string bin = BinDir().string() + "/";
  const std::vector<StageCase> cases = {
      // COLMAP's mapper is not deterministic across runs: only the record (its flags) is compared.
      {"sfm", bin + "carf_sfm -q --single-camera --camera-model SIMPLE_PINHOLE --images " + Quote(Scene() / "images"), "",
       {"!commit.moved@1"}},
      {"pretrain", bin + "carf_pretrain -q --steps 160 --max-gaussians 3000 --checkpoint-every 40",
       "gaussians/point_cloud.ply", {"checkpoint.written@2", "write.rename@1", "!commit.journal", "!commit.moved@1"}},
      {"masks",
       bin + "carf_import_masks -q --max-area-fraction 0.2 --masks " + Quote(masks_source) + " --queries " +
           Quote(Scene() / "queries.txt"),
       "masks/manifest.json", {"write.rename@1", "!commit.journal", "!commit.aside@1", "!commit.moved@2"}},
      {"pairs", bin + "carf_mine_pairs -q --min-overlap 0.25", "pairs/pairs.tsv",
       {"write.rename@1", "!commit.journal", "!commit.moved@1"}},
      {"train", bin + "carf_train -q --steps 28 --checkpoint-every 8", "field/field.safetensors",
       {"checkpoint.written@2", "write.rename@1", "!commit.journal", "!commit.moved@1"}},
      {"render", bin + "carf_query -q --all-queries --train-views", "renders/index.csv",
       {"write.rename@1", "!commit.journal", "!commit.moved@1"}},
      {"eval", bin + "carf_eval -q --max-pairs 2 --ground-truth " + Quote(Scene() / "ground_truth"), "eval/per_query.csv",
       {"write.rename@1", "!commit.journal", "!commit.recorded"}},
  };
  for (const StageCase& c : cases) {
    SCOPED_TRACE(c.stage);
    const nlohmann::json old_record = Record(Base(), c.stage);
    auto output = [&](const fs::path& ws) { return c.output.empty() ? std::string() : ReadFile(ws / c.output); };
    const std::string old_output = output(Base());
    // The uninterrupted new run.
    const fs::path reference = Fresh("reference");
    auto r = RunCommand(c.command + " --workspace " + Quote(reference));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const nlohmann::json new_record = Record(reference, c.stage);
    const std::string new_output = output(reference);
    ASSERT_NE(new_record, old_record) << "the changed flag must change the record";

    for (const std::string& spec : c.points) {
      const bool after_journal = spec[0] == '!';
      const std::string point = after_journal ? spec.substr(1) : spec;
      SCOPED_TRACE(point);
      const fs::path ws = Fresh("killed");
      r = RunCommand("CARF_KILL_AT=" + point + " " + c.command + " --workspace " + Quote(ws));
      ASSERT_EQ(r.exit_code, 128 + 9) << "not killed at " << point << ":\n" << r.output;
      // Whatever opens the workspace next (here a --check, read-only) sees one whole state.
      RunCommand(c.command + " --workspace " + Quote(ws) + " --check");
      EXPECT_FALSE(fs::exists(ws / ".commit.json"));
      EXPECT_EQ(Record(ws, c.stage), after_journal ? new_record : old_record);
      EXPECT_TRUE(output(ws) == (after_journal ? new_output : old_output)) << c.output;
      // The rerun, without --force, ends where the uninterrupted run ended
      // (a training killed after a checkpoint resumes from it, as the pipeline does).
      const bool resume = point.rfind("checkpoint.", 0) == 0;
      r = RunCommand(c.command + " --workspace " + Quote(ws) + (resume ? " --resume" : ""));
      ASSERT_EQ(r.exit_code, 0) << r.output;
      EXPECT_EQ(Record(ws, c.stage), new_record);
      EXPECT_TRUE(output(ws) == new_output) << c.output << " differs from the uninterrupted run's";
    }
  }
}

// A filesystem of its own (tmpfs), unmounted at scope exit; mounted() is
// false where mounting is not allowed (not root).
class SmallDisk {
 public:
  SmallDisk(const fs::path& dir, uintmax_t bytes) : dir_(dir) {
    fs::create_directories(dir_);
    mounted_ = RunCommand("mount -t tmpfs -o size=" + std::to_string(bytes / 1024 + 1) + "k tmpfs " + Quote(dir_) +
                          " 2>&1").exit_code == 0;
  }
  ~SmallDisk() {
    if (mounted_) RunCommand("umount " + Quote(dir_));
  }
  bool mounted() const { return mounted_; }
  // Fills the disk with a file until only `bytes` are left.
  void LeaveFree(uintmax_t bytes) const {
    const uintmax_t free = fs::space(dir_).available;
    std::ofstream filler(dir_ / "filler", std::ios::binary);
    const std::string block(1 << 16, '\0');
    for (uintmax_t n = 0; n + bytes < free; n += block.size()) {
      filler.write(block.data(), static_cast<std::streamsize>(std::min<uintmax_t>(block.size(), free - bytes - n)));
    }
  }
  void MakeReadOnly() const { RunCommand("mount -o remount,ro " + Quote(dir_)); }

 private:
  fs::path dir_;
  bool mounted_ = false;
};

uintmax_t FolderBytes(const fs::path& dir) {
  uintmax_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) n += e.file_size();
  }
  return n;
}

size_t Lines(const std::string& s) {
  size_t n = 0;
  for (char ch : s) n += ch == '\n';
  return n;
}

// A stage that cannot write its outputs — the disk fills up under it, or the
// workspace is on a read-only filesystem — exits 1 with one line that says
// so, and the workspace keeps its previous outputs and record.
TEST_F(StageKillTest, AFullOrReadOnlyDiskIsOneLineAndExit1AndThePreviousStateSurvives) {
  const std::string bin = BinDir().string() + "/";
  struct DiskCase {
    std::string stage, command, output;
    bool read_only;
  };
  const std::vector<DiskCase> cases = {
      {"pretrain", bin + "carf_pretrain -q --steps 160 --max-gaussians 3000", "gaussians/point_cloud.ply", false},
      {"train", bin + "carf_train -q --steps 26", "field/field.safetensors", false},
      {"pairs", bin + "carf_mine_pairs -q --min-overlap 0.25", "pairs/pairs.tsv", true},
  };
  for (const DiskCase& c : cases) {
    SCOPED_TRACE(c.stage);
    // The workspace, then 32 KiB left: room to start, never for the stage's outputs.
    const fs::path mount = dir_->path() / ("disk_" + c.stage);
    const SmallDisk disk(mount, 2 * FolderBytes(Base()) + (8 << 20));
    if (!disk.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
    const fs::path ws = mount / "ws";
    fs::copy(Base(), ws, fs::copy_options::recursive);
    disk.LeaveFree(32 << 10);
    if (c.read_only) disk.MakeReadOnly();
    const nlohmann::json old_record = Record(ws, c.stage);
    const std::string old_output = ReadFile(ws / c.output);
    const auto r = RunCommand(c.command + " --workspace " + Quote(ws));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_EQ(Lines(r.output), 1u) << r.output;
    EXPECT_NE(r.output.find(c.read_only ? "Read-only file system" : "No space left on device"), std::string::npos) << r.output;
    EXPECT_EQ(Record(ws, c.stage), old_record);
    EXPECT_TRUE(ReadFile(ws / c.output) == old_output);
    EXPECT_FALSE(fs::exists(ws / ".commit.json"));
  }
}

}  // namespace
}  // namespace carf::testing
