#include "carf/core/test_split.h"

#include <gtest/gtest.h>

#include <fstream>

#include "carf/core/error.h"
#include "carf/core/workspace.h"
#include "testing/test_util.h"

namespace carf {
namespace {

using carf::testing::TempDir;

const std::vector<std::string> kNames = {"c.jpg", "a.jpg", "b.jpg", "d.jpg", "e.jpg", "f.jpg", "g.jpg", "h.jpg",
                                         "i.jpg", "j.jpg"};

void WriteList(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

TEST(TestSplitTest, DefaultIsEveryEighthByNameAndNotRecorded) {
  TempDir dir;
  Workspace ws = Workspace::Open(dir / "ws", Workspace::Mode::kCreate);
  const TestSplit s = ResolveTestSplit(ws, kNames, {}, false);
  EXPECT_EQ(s.test_views, (std::vector<std::string>{"a.jpg", "i.jpg"}));
  EXPECT_FALSE(s.recorded);
  EXPECT_TRUE(ws.Entry("split").is_null());
}

TEST(TestSplitTest, AFileIsRecordedThenUsedAndADifferentOneRefused) {
  TempDir dir;
  WriteList(dir / "test.txt", "# held out\nb.jpg\n\nd\n");
  WriteList(dir / "other.txt", "e.jpg\n");
  {
    Workspace ws = Workspace::Open(dir / "ws", Workspace::Mode::kCreate);
    const TestSplit s = ResolveTestSplit(ws, kNames, dir / "test.txt", false);
    EXPECT_EQ(s.test_views, (std::vector<std::string>{"b.jpg", "d.jpg"}));  // stems resolve to names
    EXPECT_TRUE(s.recorded);
  }
  Workspace ws = Workspace::Open(dir / "ws", Workspace::Mode::kExisting);
  EXPECT_EQ(ResolveTestSplit(ws, kNames, {}, false).test_views, (std::vector<std::string>{"b.jpg", "d.jpg"}));
  EXPECT_EQ(ResolveTestSplit(ws, kNames, dir / "test.txt", false).test_views.size(), 2u);  // the same list is fine
  EXPECT_THROW(ResolveTestSplit(ws, kNames, dir / "other.txt", false), InputError);
  EXPECT_EQ(ResolveTestSplit(ws, kNames, dir / "other.txt", true).test_views, (std::vector<std::string>{"e.jpg"}));
  EXPECT_EQ(ResolveTestSplit(ws, kNames, {}, false).test_views, (std::vector<std::string>{"e.jpg"}));
}

TEST(TestSplitTest, BadFilesAreRefused) {
  TempDir dir;
  Workspace ws = Workspace::Open(dir / "ws", Workspace::Mode::kCreate);
  WriteList(dir / "unknown.txt", "zzz.jpg\n");
  WriteList(dir / "empty.txt", "# nothing\n");
  EXPECT_THROW(ResolveTestSplit(ws, kNames, dir / "unknown.txt", false), InputError);
  EXPECT_THROW(ResolveTestSplit(ws, kNames, dir / "empty.txt", false), InputError);
  EXPECT_THROW(ResolveTestSplit(ws, kNames, dir / "missing.txt", false), InputError);
  EXPECT_TRUE(ws.Entry("split").is_null());
}

}  // namespace
}  // namespace carf
