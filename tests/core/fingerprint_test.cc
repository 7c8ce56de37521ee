#include "carf/core/fingerprint.h"

#include <gtest/gtest.h>

#include "carf/core/files.h"
#include "testing/test_util.h"

namespace carf {
namespace {

TEST(Fingerprint, KnownFnv1aValues) {
  // Published FNV-1a 64-bit test vectors.
  EXPECT_EQ(FingerprintString(""), "fnv1a64:cbf29ce484222325");
  EXPECT_EQ(FingerprintString("a"), "fnv1a64:af63dc4c8601ec8c");
  EXPECT_EQ(FingerprintString("foobar"), "fnv1a64:85944171f73967e8");
}

TEST(Fingerprint, FilesChangeWithContentNameAndOrder) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp / "a.png", "1234");
  WriteFileAtomic(tmp / "b.png", "5678");
  const auto base = FingerprintFiles(tmp.path(), {"a.png", "b.png"});
  EXPECT_EQ(base, FingerprintFiles(tmp.path(), {"a.png", "b.png"}));
  EXPECT_NE(base, FingerprintFiles(tmp.path(), {"b.png", "a.png"}));
  WriteFileAtomic(tmp / "b.png", "5679");
  EXPECT_NE(base, FingerprintFiles(tmp.path(), {"a.png", "b.png"}));
  EXPECT_EQ(FingerprintFile(tmp / "a.png"), FingerprintString("1234"));
}

}  // namespace
}  // namespace carf
