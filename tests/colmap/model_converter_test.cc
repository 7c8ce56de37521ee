// Our reader and writer against files written by the real `colmap` binary.
#include <gtest/gtest.h>

#include "carf/colmap/colmap_cli.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/core/files.h"
#include "model_factory.h"
#include "testing/test_util.h"

namespace carf::colmap {
namespace {

bool HaveColmap() {
  try {
    ColmapCli().Version();
    return true;
  } catch (const Error&) {
    return false;
  }
}

void Convert(const fs::path& in, const fs::path& out, const std::string& type) {
  fs::create_directories(out);
  ColmapCli().RunChecked("model_converter",
                         {"--input_path", in.string(), "--output_path", out.string(), "--output_type", type});
}

TEST(ModelConverter, OurBinaryReadByColmapAndWrittenBackAsText) {
  if (!HaveColmap()) GTEST_SKIP() << "colmap not installed";
  carf::testing::TempDir tmp;
  const Reconstruction rec = testing::MakeRandomReconstruction(11);
  WriteReconstruction(rec, tmp / "ours_bin", ModelFormat::kBinary);
  Convert(tmp / "ours_bin", tmp / "colmap_txt", "TXT");
  ASSERT_EQ(DetectModelFormat(tmp / "colmap_txt"), ModelFormat::kText);
  // COLMAP's text writer keeps 17 digits in 3.8; allow a relative 1e-12 anyway.
  EXPECT_TRUE(testing::ModelsEqual(rec, ReadReconstruction(tmp / "colmap_txt"), 1e-12));
}

TEST(ModelConverter, OurTextReadByColmapAndWrittenBackAsBinary) {
  if (!HaveColmap()) GTEST_SKIP() << "colmap not installed";
  carf::testing::TempDir tmp;
  const Reconstruction rec = testing::MakeRandomReconstruction(12);
  WriteReconstruction(rec, tmp / "ours_txt", ModelFormat::kText);
  Convert(tmp / "ours_txt", tmp / "colmap_bin", "BIN");
  ASSERT_EQ(DetectModelFormat(tmp / "colmap_bin"), ModelFormat::kBinary);
  // COLMAP renormalises quaternions when reading, hence the 1e-12 tolerance.
  EXPECT_TRUE(testing::ModelsEqual(rec, ReadReconstruction(tmp / "colmap_bin"), 1e-12));
}

}  // namespace
}  // namespace carf::colmap
