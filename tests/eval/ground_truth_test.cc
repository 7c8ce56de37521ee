// Each ground-truth layout on a crafted folder: detected, mapped onto the
// queries, decoded in the original frame; unknown queries warned about and
// skipped; no layout, a wrong size and an ambiguous LERF-OVS folder refused.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "carf/core/error.h"
#include "carf/core/files.h"
#include "carf/eval/ground_truth.h"
#include "carf/eval/language_level.h"
#include "carf/masks/mask_io.h"
#include "testing/test_util.h"

namespace carf::eval {
namespace {

namespace fs = std::filesystem;

masks::QuerySet Queries() {
  return masks::QuerySet({{"q000", "the red chair", std::string("chair")},
                          {"q001", "the wooden table", std::string("table")},
                          {"q002", "lamp", std::nullopt}});
}

masks::MaskImage Rect(int x0, int y0, int x1, int y1) {
  masks::MaskImage m(16, 12);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) m.at(x, y) = 255;
  }
  return m;
}

bool Contains(const std::vector<std::string>& warnings, const std::string& part) {
  for (const std::string& w : warnings) {
    if (w.find(part) != std::string::npos) return true;
  }
  return false;
}

class GroundTruthTest : public ::testing::Test {
 protected:
  fs::path Dir(const std::string& name) {
    const fs::path d = tmp_.path() / name;
    fs::create_directories(d);
    return d;
  }
  carf::testing::TempDir tmp_;
};

TEST_F(GroundTruthTest, InstanceMasksByObject) {
  const fs::path d = Dir("im");
  fs::create_directories(d / "instance_masks/chair");
  masks::WriteMaskPng(Rect(0, 0, 4, 4), d / "instance_masks/chair/view_00.png");
  WriteFileAtomic(d / "test_views.txt", "view_00.jpg\n");
  const GroundTruth gt = GroundTruth::Open(d, Queries());
  EXPECT_EQ(gt.layout(), TruthLayout::kInstanceMasks);
  EXPECT_EQ(gt.test_views(), std::vector<std::string>{"view_00.jpg"});
  const auto m = gt.Mask("q000", "view_00.jpg", 16, 12);  // by name, the file by stem
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(masks::MaskArea(*m), 16u);
  EXPECT_FALSE(gt.Mask("q000", "view_01.jpg", 16, 12).has_value());
  EXPECT_TRUE(gt.HasQuery("q000"));
  EXPECT_FALSE(gt.HasQuery("q001"));  // no table folder
  EXPECT_TRUE(Contains(gt.warnings(), "no object column"));
  EXPECT_THROW(gt.Mask("q000", "view_00.jpg", 16, 13), InputError);  // wrong size, names the file
}

TEST_F(GroundTruthTest, InstanceLabelMapsThroughSceneJson) {
  const fs::path d = Dir("labels");
  fs::create_directories(d / "instances");
  cv::Mat labels(12, 16, CV_16UC1, cv::Scalar(0));
  labels(cv::Rect(0, 0, 3, 2)) = 1;    // chair: 6 pixels
  labels(cv::Rect(5, 5, 4, 4)) = 300;  // table: label above 255 needs 16 bits
  cv::imwrite((d / "instances/view_00.png").string(), labels);
  WriteFileAtomic(d / "scene.json", R"({"objects": [{"id": "chair", "label": 1}, {"id": "table", "label": 300}]})");
  const GroundTruth gt = GroundTruth::Open(d, Queries());
  EXPECT_EQ(gt.layout(), TruthLayout::kInstanceLabels);
  EXPECT_EQ(masks::MaskArea(*gt.Mask("q000", "view_00", 16, 12)), 6u);
  EXPECT_EQ(masks::MaskArea(*gt.Mask("q001", "view_00", 16, 12)), 16u);
  EXPECT_FALSE(gt.HasQuery("q002"));
}

TEST_F(GroundTruthTest, RefLerfBySentence) {
  const fs::path d = Dir("reflerf");
  fs::create_directories(d / "json");
  fs::create_directories(d / "gt_mask");
  masks::WriteMaskPng(Rect(2, 2, 6, 5), d / "gt_mask/view_03_chair.png");
  WriteFileAtomic(d / "json/view_03.json",
                  R"({"object": [{"category": "chair", "segmentation": "view_03_chair.png",
                                  "sentence": ["The red chair", "a chair nobody asked about"]}]})");
  const GroundTruth gt = GroundTruth::Open(d, Queries());
  EXPECT_EQ(gt.layout(), TruthLayout::kRefLerf);
  EXPECT_EQ(masks::MaskArea(*gt.Mask("q000", "view_03.jpg", 16, 12)), 12u);  // case-folded text match
  EXPECT_EQ(gt.num_masks(), 1u);
  EXPECT_TRUE(Contains(gt.warnings(), "nobody asked"));
}

TEST_F(GroundTruthTest, LerfOvsPolygonsUnitedPerCategory) {
  const fs::path d = Dir("ovs");
  fs::create_directories(d / "label/kitchen");
  WriteFileAtomic(d / "label/kitchen/frame_00001.json", R"({
    "info": {"name": "frame_00001.jpg", "width": 16, "height": 12},
    "objects": [{"category": "lamp", "bbox": [0, 0, 3, 3], "segmentation": [[0, 0], [3, 0], [3, 3], [0, 3]]},
                {"category": "Lamp", "segmentation": [[10, 6], [13, 6], [13, 9], [10, 9]]},
                {"category": "sofa", "segmentation": [[5, 5], [6, 5], [6, 6]]}]})");
  const GroundTruth gt = GroundTruth::Open(d, Queries());
  EXPECT_EQ(gt.layout(), TruthLayout::kLerfOvs);
  // cv::fillPoly includes the boundary: each 3x3-unit square covers 4x4 pixels.
  EXPECT_EQ(masks::MaskArea(*gt.Mask("q002", "frame_00001.jpg", 16, 12)), 32u);
  EXPECT_TRUE(Contains(gt.warnings(), "sofa"));
  // Two scenes under label/: the user must name one.
  fs::create_directories(d / "label/ramen");
  fs::copy_file(d / "label/kitchen/frame_00001.json", d / "label/ramen/frame_00001.json");
  EXPECT_THROW(GroundTruth::Open(d, Queries()), InputError);
  EXPECT_EQ(GroundTruth::Open(d / "label/ramen", Queries()).layout(), TruthLayout::kLerfOvs);
}

TEST_F(GroundTruthTest, QueryFoldersAndUnknownIds) {
  const fs::path d = Dir("plain");
  fs::create_directories(d / "q001");
  fs::create_directories(d / "q999");
  masks::WriteMaskPng(Rect(0, 0, 16, 1), d / "q001/view_05.png");
  masks::WriteMaskPng(Rect(0, 0, 16, 1), d / "q999/view_05.png");
  const GroundTruth gt = GroundTruth::Open(d, Queries());
  EXPECT_EQ(gt.layout(), TruthLayout::kQueryFolders);
  EXPECT_EQ(masks::MaskArea(*gt.Mask("q001", "view_05.jpg", 16, 12)), 16u);
  EXPECT_TRUE(Contains(gt.warnings(), "q999"));
}

TEST_F(GroundTruthTest, NoKnownLayoutIsRefusedWithWhatWasExpected) {
  const fs::path d = Dir("nothing");
  WriteFileAtomic(d / "notes.txt", "hello");
  try {
    GroundTruth::Open(d, Queries());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no known layout"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("instance_masks"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GroundTruth::Open(d / "missing", Queries()), InputError);
  // Folders of masks for queries the field does not know only: nothing to score.
  fs::create_directories(d / "zzz");
  masks::WriteMaskPng(Rect(0, 0, 1, 1), d / "zzz/view_00.png");
  EXPECT_THROW(GroundTruth::Open(d, Queries()), InputError);
}

TEST_F(GroundTruthTest, LevelsFromMetadataFiles) {
  const fs::path d = Dir("levels");
  WriteFileAtomic(d / "queries.json", R"([{"id": "q000", "level": 1, "relation": "none"},
    {"id": "q001", "level": 2, "relation": "none"}, {"id": "q002", "level": 3, "relation": "next_to"},
    {"id": "q003", "level": 3, "relation": "superlative"}])");
  auto levels = ReadLevels(d);
  EXPECT_EQ(levels.at("q000"), LanguageLevel::kNoun);
  EXPECT_EQ(levels.at("q001"), LanguageLevel::kAttribute);
  EXPECT_EQ(levels.at("q002"), LanguageLevel::kSpatial);
  EXPECT_EQ(levels.at("q003"), LanguageLevel::kAttribute);
  WriteFileAtomic(d / "queries_levels.tsv", "id\tlevel\nq000\tspatial\n");  // the explicit file wins
  levels = ReadLevels(d);
  EXPECT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels.at("q000"), LanguageLevel::kSpatial);
  WriteFileAtomic(d / "queries_levels.tsv", "q000\tverb\n");
  EXPECT_THROW(ReadLevels(d), InputError);
  EXPECT_TRUE(ReadLevels(Dir("empty")).empty());
}

}  // namespace
}  // namespace carf::eval
