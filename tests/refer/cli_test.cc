// carf_train and carf_query as executables: bad input is one line on stderr and exit 2.
#include <gtest/gtest.h>

#include "carf/core/workspace.h"
#include "testing/test_util.h"

namespace carf::refer {
namespace {

using carf::testing::BinDir;
using carf::testing::Quote;
using carf::testing::RunCommand;
using carf::testing::TempDir;

bool OneLine(const std::string& s) {
  return !s.empty() && s.back() == '\n' && s.find('\n') == s.size() - 1;
}

TEST(ReferCliTest, BadInputIsOneLineAndExitTwo) {
  if (BinDir().empty()) GTEST_SKIP() << "CARF_BIN_DIR not set";
  TempDir dir;
  Workspace::Open(dir / "ws", Workspace::Mode::kCreate);
  const std::string train = Quote(BinDir() / "carf_train"), query = Quote(BinDir() / "carf_query");

  auto r = RunCommand(train + " -w " + Quote(dir / "ws"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(OneLine(r.output)) << r.output;
  EXPECT_NE(r.output.find("carf_pretrain"), std::string::npos) << r.output;

  r = RunCommand(train + " -w " + Quote(dir / "ws") + " --views 0");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(OneLine(r.output)) << r.output;

  r = RunCommand(train + " -w " + Quote(dir / "ws") + " --cam-fusion sideways");
  EXPECT_EQ(r.exit_code, 2) << r.output;

  r = RunCommand(train + " -w " + Quote(dir / "ws") + " --method lift --steps 10");  // a training flag
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(OneLine(r.output)) << r.output;
  EXPECT_NE(r.output.find("--steps"), std::string::npos) << r.output;

  r = RunCommand(train + " -w " + Quote(dir / "nowhere"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(OneLine(r.output)) << r.output;

  r = RunCommand(query + " -w " + Quote(dir / "ws") + " -t 'the red chair'");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(OneLine(r.output)) << r.output;
  EXPECT_NE(r.output.find("carf_train"), std::string::npos) << r.output;

  r = RunCommand(query + " -w " + Quote(dir / "ws"));  // no --text
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

}  // namespace
}  // namespace carf::refer
