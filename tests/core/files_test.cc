#include "carf/core/files.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"
#include "testing/test_util.h"

namespace carf {
namespace {

size_t CountEntries(const fs::path& dir) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

TEST(Files, WriteFileAtomicReplacesContentAndLeavesNoTemporary) {
  testing::TempDir tmp;
  const fs::path p = tmp / "a.txt";
  WriteFileAtomic(p, "first");
  WriteFileAtomic(p, "second");
  EXPECT_EQ(ReadFile(p), "second");
  EXPECT_EQ(CountEntries(tmp.path()), 1u);
}

TEST(Files, UncommittedAtomicFileKeepsPreviousContent) {
  testing::TempDir tmp;
  const fs::path p = tmp / "a.txt";
  WriteFileAtomic(p, "valid");
  {
    AtomicOutputFile f(p);
    f.stream() << "half-writt";
    EXPECT_TRUE(fs::exists(f.temp_path()));
    // destroyed without Commit(): as if the process failed mid-write
  }
  EXPECT_EQ(ReadFile(p), "valid");
  EXPECT_EQ(CountEntries(tmp.path()), 1u);
}

TEST(Files, ReadFileOfMissingFileIsInputErrorNamingIt) {
  try {
    ReadFile("/nonexistent/x.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.json"), std::string::npos);
  }
}

TEST(Files, ReplaceDirectorySwapsAndRemovesOld) {
  testing::TempDir tmp;
  fs::create_directories(tmp / "target");
  WriteFileAtomic(tmp / "target" / "old.txt", "old");
  fs::create_directories(tmp / "staged");
  WriteFileAtomic(tmp / "staged" / "new.txt", "new");
  ReplaceDirectory(tmp / "staged", tmp / "target");
  EXPECT_TRUE(fs::exists(tmp / "target" / "new.txt"));
  EXPECT_FALSE(fs::exists(tmp / "target" / "old.txt"));
  EXPECT_FALSE(fs::exists(tmp / "staged"));
  EXPECT_EQ(CountEntries(tmp.path()), 1u);
}

TEST(Files, ListImageFilesFiltersSortsAndRecurses) {
  testing::TempDir tmp;
  for (const char* n : {"b.JPG", "a.png", "notes.txt", ".hidden.png", "sub/c.jpeg"}) {
    fs::create_directories((tmp / n).parent_path());
    WriteFileAtomic(tmp / n, "x");
  }
  const auto files = ListImageFiles(tmp.path());
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0], "a.png");
  EXPECT_EQ(files[1], "b.JPG");
  EXPECT_EQ(files[2], fs::path("sub/c.jpeg"));
}

TEST(Files, LinkOrCopyFileProducesSameBytes) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp / "src.bin", std::string("\0\1\2", 3));
  LinkOrCopyFile(tmp / "src.bin", tmp / "out" / "dst.bin");
  EXPECT_EQ(ReadFile(tmp / "out" / "dst.bin"), std::string("\0\1\2", 3));
}

}  // namespace
}  // namespace carf

namespace carf {
namespace {

TEST(LastCsvNumberTest, LastFieldOfTheLastLine) {
  EXPECT_DOUBLE_EQ(LastCsvNumber("10,0.5,1.25\n20,0.4,2.5\n"), 2.5);
  EXPECT_DOUBLE_EQ(LastCsvNumber("10,0.5,1.25\n20,0.4,2.5\n\n\n"), 2.5);
  EXPECT_DOUBLE_EQ(LastCsvNumber("10,0.5,7"), 7.0);
  EXPECT_DOUBLE_EQ(LastCsvNumber(""), 0.0);
  EXPECT_DOUBLE_EQ(LastCsvNumber("no commas here\n"), 0.0);
  EXPECT_DOUBLE_EQ(LastCsvNumber("1,2,3\nbroken,x\n"), 0.0);  // unparsable: the offset is lost, nothing throws
}

}  // namespace
}  // namespace carf
