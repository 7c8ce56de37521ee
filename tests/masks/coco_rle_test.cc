#include "carf/masks/coco_rle.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "carf/core/error.h"
#include "testing/test_util.h"

namespace carf::masks {
namespace {

nlohmann::json Reference() {
  std::ifstream in(carf::testing::SourceDir() / "tests/masks/data/coco_reference.json");
  EXPECT_TRUE(in.good()) << "fixture missing (CARF_SOURCE_DIR)";
  return nlohmann::json::parse(in);
}

MaskImage FromRows(const nlohmann::json& c) {
  MaskImage m(c["width"].get<int>(), c["height"].get<int>());
  if (c.contains("mask_rows")) {
    for (int y = 0; y < m.height; ++y) {
      const std::string row = c["mask_rows"][y].get<std::string>();
      for (int x = 0; x < m.width; ++x) m.at(x, y) = row[x] == '1' ? 255 : 0;
    }
  } else {
    const auto r = c["rect"];  // x0, y0, x1, y1 (exclusive)
    for (int y = r[1].get<int>(); y < r[3].get<int>(); ++y)
      for (int x = r[0].get<int>(); x < r[2].get<int>(); ++x) m.at(x, y) = 255;
  }
  return m;
}

TEST(CocoRle, MatchesPycocotoolsEncodingAndDecoding) {
  const nlohmann::json ref = Reference();
  ASSERT_FALSE(ref["rle"].empty());
  for (const auto& c : ref["rle"]) {
    const MaskImage mask = FromRows(c);
    const std::string expected = c["counts"].get<std::string>();
    EXPECT_EQ(CompressRleCounts(EncodeRleCounts(mask)), expected);
    const nlohmann::json seg = {{"size", {c["height"], c["width"]}}, {"counts", expected}};
    const MaskImage decoded = DecodeCocoSegmentation(seg, 0, 0, "ref");
    EXPECT_EQ(decoded.pixels, mask.pixels) << expected;
  }
}

TEST(CocoRle, UncompressedCountsAreColumnMajor) {
  // 2x3 mask (h = 2, w = 3): column-major order (0,0),(0,1),(1,0),(1,1),(2,0),(2,1).
  const MaskImage m = DecodeRleCounts({1, 2, 3}, 2, 3, "t");
  EXPECT_EQ(m.at(0, 0), 0);
  EXPECT_EQ(m.at(0, 1), 255);
  EXPECT_EQ(m.at(1, 0), 255);
  EXPECT_EQ(m.at(1, 1), 0);
  EXPECT_EQ(m.at(2, 1), 0);
  const nlohmann::json seg = {{"size", {2, 3}}, {"counts", {1, 2, 3}}};
  EXPECT_EQ(DecodeCocoSegmentation(seg, 0, 0, "t").pixels, m.pixels);
  EXPECT_EQ(EncodeRleCounts(m), (std::vector<uint64_t>{1, 2, 3}));
  // A mask that starts with a foreground pixel begins with a zero-length run.
  MaskImage full(2, 2, 255);
  EXPECT_EQ(EncodeRleCounts(full), (std::vector<uint64_t>{0, 4}));
}

TEST(CocoRle, RoundTripOfLargeCounts) {
  const std::vector<uint64_t> counts = {0, 1, 31, 32, 1000, 5, 123456, 7, 1};
  EXPECT_EQ(DecompressRleString(CompressRleCounts(counts), "t"), counts);
}

TEST(CocoRle, MalformedInputIsInputError) {
  EXPECT_THROW(DecodeRleCounts({1, 2}, 2, 3, "t"), InputError);            // too few pixels
  EXPECT_THROW(DecodeRleCounts({5, 5}, 2, 3, "t"), InputError);            // too many
  EXPECT_THROW(DecompressRleString("4\x7f", "t"), InputError);             // bad character
  EXPECT_THROW(DecompressRleString("4h", "t"), InputError);                // truncated group (0x20 set)
  EXPECT_THROW(DecodeCocoSegmentation({{"counts", "41"}}, 0, 0, "t"), InputError);  // no size
  EXPECT_THROW(DecodeCocoSegmentation(nlohmann::json("x"), 4, 4, "t"), InputError);
  EXPECT_THROW(DecodeCocoSegmentation(nlohmann::json::parse("[[1, 2, 3]]"), 4, 4, "t"), InputError);
  try {
    DecodeRleCounts({1}, 2, 3, "ann.json: annotation 4");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("ann.json: annotation 4: ", 0), 0u) << e.what();
  }
}

TEST(CocoPolygons, CloseToPycocotoolsRasterisation) {
  const nlohmann::json ref = Reference();
  for (const auto& p : ref["polygons"]) {
    const int h = p["height"], w = p["width"];
    const MaskImage ours = DecodeCocoSegmentation(nlohmann::json::array({p["polygon"]}), h, w, "poly");
    const nlohmann::json rle = {{"size", {h, w}}, {"counts", p["counts"]}};
    const MaskImage theirs = DecodeCocoSegmentation(rle, 0, 0, "ref");
    // Different scan converters differ only on boundary pixels: fillPoly
    // also sets the pixels its outline touches (about half the perimeter).
    EXPECT_GT(MaskIoU(ours, theirs), 0.75) << p["polygon"].dump();
    EXPECT_GE(MaskArea(ours), static_cast<size_t>(p["area"].get<int>()));
    const std::vector<double> xy = p["polygon"].get<std::vector<double>>();
    double perimeter = 0;
    for (size_t i = 0; i < xy.size(); i += 2) {
      const size_t j = (i + 2) % xy.size();
      perimeter += std::hypot(xy[j] - xy[i], xy[j + 1] - xy[i + 1]);
    }
    EXPECT_LE(static_cast<double>(MaskArea(ours)), p["area"].get<double>() + 0.5 * perimeter + 4.0);
    // Every pycocotools pixel is ours too.
    for (size_t i = 0; i < ours.pixels.size(); ++i) {
      if (theirs.pixels[i]) {
        EXPECT_EQ(ours.pixels[i], 255) << i;
      }
    }
  }
  // An axis-aligned square on pixel corners covers exactly its pixels.
  const MaskImage sq = RasterizePolygons({{2, 2, 6, 2, 6, 5, 2, 5}}, 8, 8, "sq");
  EXPECT_EQ(sq.at(2, 2), 255);
  EXPECT_EQ(sq.at(5, 4), 255);
  EXPECT_EQ(sq.at(1, 2), 0);
  EXPECT_EQ(sq.at(2, 1), 0);
  EXPECT_GE(MaskArea(sq), 12u);
  EXPECT_LE(MaskArea(sq), 20u);
}

}  // namespace
}  // namespace carf::masks
