// Replays every fuzz target over its seed corpus (tests/fuzz/corpus/<target>/)
// and the inputs of crashes the fuzzers found (tests/fuzz/regressions/<target>/):
// each must give a value or an InputError naming the file, without a crash
// (run under scripts/sanitize.sh this also replays them with ASan/UBSan).
// Seeds must parse: a target whose seeds fail starts the fuzzer on error paths.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <spdlog/spdlog.h>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "fuzz_target.h"

namespace carf::fuzz {
namespace {

fs::path FuzzDir() { return fs::path(CARF_FUZZ_DIR); }

std::vector<fs::path> FilesIn(const fs::path& dir) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::string> TargetNames() {
  std::vector<std::string> names;
  for (const auto& [name, fn] : Targets()) names.push_back(name);
  return names;
}

// Runs `target` on `file`'s bytes; "" when the contract held, else the violation.
std::string Replay(TargetFunction target, const fs::path& file) {
  const std::string bytes = ReadFile(file);
  const FuzzInput input(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  try {
    target(input);
  } catch (const Violation& v) {
    return v.what();
  }
  return "";
}

class ReplayTest : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() { spdlog::set_level(spdlog::level::off); }
};

TEST_P(ReplayTest, SeedsParseAndEveryInputGivesAValueOrAnInputErrorNamingTheFile) {
  const TargetFunction target = Targets().at(GetParam());
  const auto seeds = FilesIn(FuzzDir() / "corpus" / GetParam());
  ASSERT_FALSE(seeds.empty()) << "no seed corpus in tests/fuzz/corpus/" << GetParam();
  for (const fs::path& seed : seeds) {
    EXPECT_EQ(Replay(target, seed), "") << seed;
    EXPECT_EQ(LastOutcome(), Outcome::kValue) << seed << " is refused: " << LastError();
  }
  for (const fs::path& input : FilesIn(FuzzDir() / "regressions" / GetParam())) {
    EXPECT_EQ(Replay(target, input), "") << input;
  }
}

INSTANTIATE_TEST_SUITE_P(Targets, ReplayTest, ::testing::ValuesIn(TargetNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

TEST(FuzzCorpus, EveryFolderNamesATarget) {
  for (const char* kind : {"corpus", "regressions"}) {
    if (!fs::is_directory(FuzzDir() / kind)) continue;
    for (const auto& e : fs::directory_iterator(FuzzDir() / kind)) {
      EXPECT_TRUE(Targets().count(e.path().filename().string())) << e.path() << " names no target";
    }
  }
}

// The contract check itself: what passes and what is a violation.
TEST(FuzzHarness, OnlyValuesAndInputErrorsNamingTheFilePass) {
  const fs::path file = "/somewhere/cameras.bin";
  EXPECT_NO_THROW(ExpectValueOrInputError(file, [] {}));
  EXPECT_EQ(LastOutcome(), Outcome::kValue);
  EXPECT_NO_THROW(ExpectValueOrInputError(file, [] { throw InputError("cameras.bin: truncated"); }));
  EXPECT_EQ(LastOutcome(), Outcome::kInputError);
  EXPECT_THROW(ExpectValueOrInputError(file, [] { throw InputError("truncated"); }), Violation);
  EXPECT_THROW(ExpectValueOrInputError(file, [] { throw Error("cameras.bin: disk"); }), Violation);
  EXPECT_THROW(ExpectValueOrInputError(file, [] { throw std::out_of_range("map::at"); }), Violation);
}

}  // namespace
}  // namespace carf::fuzz
