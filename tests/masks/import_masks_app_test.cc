// End-to-end tests of carf_import_masks on workspaces imported with carf_sfm
// from crafted COLMAP projects (PINHOLE: no warp; OPENCV: warp) and from a
// small carf_synth scene (png and candidates layouts).
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "apps/sfm_test_util.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/masks/coco_rle.h"
#include "carf/masks/frame_warp.h"
#include "carf/masks/mask_io.h"

namespace carf::masks {
namespace {

using namespace carf::testing;
using colmap::CameraModelId;
using colmap::ModelFormat;
using nlohmann::json;

std::string Importer() { return Quote(BinDir() / "carf_import_masks"); }

// Workspaces are built once per process and copied per test.
fs::path BaseDir() {
  static TempDir* dir = new TempDir();
  return dir->path();
}

fs::path BaseWorkspace(bool distorted) {
  const fs::path ws = BaseDir() / (distorted ? "ws_opencv" : "ws_pinhole");
  if (fs::exists(ws)) return ws;
  const fs::path proj = BaseDir() / (distorted ? "proj_opencv" : "proj_pinhole");
  if (distorted) {
    MakeProject(proj, CameraModelId::kOpenCV, {120, 118, 80, 60, 0.08, -0.02, 0.001, 0.002}, ModelFormat::kText,
                "sparse/0");
  } else {
    MakeProject(proj, CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0");
  }
  const auto r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(proj) + " --workspace " + Quote(ws));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return ws;
}

fs::path CopyWorkspace(bool distorted, const fs::path& dst) {
  fs::copy(BaseWorkspace(distorted), dst, fs::copy_options::recursive);
  return dst;
}

void WriteQueries(const fs::path& path) {
  WriteFileAtomic(path, "# test queries\nq000\tthe red ball\tobj0\nq001\tthe ball on the left\tobj0\nthe cube\n");
}

MaskImage Disc(int w, int h, double cx, double cy, double r, uint8_t value = 255) {
  MaskImage m(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy) < r * r) m.at(x, y) = value;
  return m;
}

void WriteMask(const MaskImage& m, const fs::path& path) {
  fs::create_directories(path.parent_path());
  WriteMaskPng(m, path);
}

json ReadJson(const fs::path& p) { return json::parse(ReadFile(p)); }

// Every file below `ws` except the lock, for "nothing was written" checks.
std::map<std::string, std::string> WsSnapshot(const fs::path& ws) {
  auto s = Snapshot(ws);
  s.erase(".carf.lock");
  return s;
}

struct ImportRun {
  int exit_code;
  std::string output;
};

ImportRun Import(const fs::path& ws, const std::string& args) {
  const auto r = RunCommand(Importer() + " -q --workspace " + Quote(ws) + " " + args);
  return {r.exit_code, r.output};
}

// ---------------------------------------------------------------------------

TEST(ImportMasks, PngFolderIntoPinholeWorkspace) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  const MaskImage a = Disc(160, 120, 50, 40, 12);
  const MaskImage soft = Disc(160, 120, 90, 60, 20, 180);
  WriteMask(a, tmp / "m" / "q000" / "img_0.png");
  WriteMask(soft, tmp / "m" / "q000" / "img_1.png");
  WriteMask(a, tmp / "m" / "q002" / "img_2.png");
  const ImportRun r = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // Taken as is: the PINHOLE workspace's frames coincide.
  EXPECT_EQ(ReadMaskFile(ws / "masks/q000/img_0.png").mask.pixels, a.pixels);
  EXPECT_EQ(ReadMaskFile(ws / "masks/q000/img_1.png").mask.pixels, soft.pixels);  // confidences kept
  EXPECT_TRUE(fs::exists(ws / "masks/q002/img_2.png"));
  const json manifest = ReadJson(ws / "masks/manifest.json");
  EXPECT_EQ(manifest["format"], "carf-masks");
  EXPECT_EQ(manifest["source_format"], "png");
  ASSERT_EQ(manifest["masks"].size(), 3u);
  EXPECT_EQ(manifest["masks"][0]["frame"], "undistorted");
  EXPECT_EQ(manifest["queries"]["q000"]["num_views"], 2);
  EXPECT_EQ(manifest["queries"]["q001"]["num_views"], 0);
  EXPECT_EQ(manifest["queries"]["q000"]["views_without_mask"], json::array({"img_2.png"}));
  const json queries = ReadJson(ws / "queries.json");
  ASSERT_EQ(queries["queries"].size(), 3u);
  EXPECT_EQ(queries["queries"][2]["id"], "q002");
  EXPECT_EQ(queries["queries"][2]["text"], "the cube");
  EXPECT_EQ(queries["queries"][0]["object"], "obj0");
  // Summary table and the stage record.
  EXPECT_NE(r.output.find("q000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("mean area"), std::string::npos) << r.output;
  const auto w = Workspace::Open(ws, Workspace::Mode::kReadOnly);
  EXPECT_EQ(w.Stage("masks").status, StageStatus::kDone);
  EXPECT_EQ(w.Stage("masks").results["num_masks"], 3);
  EXPECT_FALSE(fs::exists(ws / ".staging"));
  // Up to date on a second run, re-imported with --force.
  const ImportRun again = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m"));
  EXPECT_NE(again.output.find("up to date"), std::string::npos) << again.output;
  const ImportRun forced = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m") + " --force");
  EXPECT_EQ(forced.exit_code, 0);
  EXPECT_EQ(forced.output.find("up to date"), std::string::npos) << forced.output;
}

TEST(ImportMasks, DistortedWorkspaceWarpsOriginalFrameMasks) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(true, tmp / "ws");
  const auto und = colmap::ReadReconstruction(ws / "colmap/undistorted/sparse");
  const auto orig = colmap::ReadReconstruction(ws / "colmap/sparse/0");
  const colmap::Camera& ucam = und.cameras.at(und.FindImageByName("img_0.png")->camera_id);
  const colmap::Camera& ocam = orig.cameras.at(orig.FindImageByName("img_0.png")->camera_id);
  ASSERT_EQ(ocam.width, 160u);
  const int uw = static_cast<int>(ucam.width), uh = static_cast<int>(ucam.height);
  ASSERT_FALSE(uw == 160 && uh == 120) << "the undistorter kept the size; the test needs them apart";
  WriteQueries(tmp / "queries.txt");
  const MaskImage in_orig = Disc(160, 120, 130, 25, 14);  // near a corner: distortion moves it most
  const MaskImage in_und = Disc(uw, uh, uw / 2.0, uh / 2.0, 10);
  WriteMask(in_orig, tmp / "m" / "q000" / "img_0.png");
  WriteMask(in_und, tmp / "m" / "q000" / "img_1.png");
  const ImportRun r = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const MaskImage out0 = ReadMaskFile(ws / "masks/q000/img_0.png").mask;
  ASSERT_EQ(out0.width, uw);
  ASSERT_EQ(out0.height, uh);
  // Independent check through the camera models: the disc's centre ray.
  const Eigen::Vector2d ray = ocam.CamFromImg(Eigen::Vector2d(130, 25));
  const Eigen::Vector2d expected = ucam.ImgFromCam(ray);
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < uh; ++y)
    for (int x = 0; x < uw; ++x)
      if (out0.at(x, y) == 255) sx += x + 0.5, sy += y + 0.5, ++n;
  ASSERT_GT(n, 100);
  EXPECT_NEAR(sx / n, expected.x(), 1.0);
  EXPECT_NEAR(sy / n, expected.y(), 1.0);
  EXPECT_GT(std::abs(expected.x() - 130) + std::abs(expected.y() - 25), 1.0);  // it really moved
  EXPECT_EQ(out0.pixels, FrameWarp(ocam, ucam).Apply(in_orig).pixels);
  // A mask already in the undistorted frame is taken as is.
  EXPECT_EQ(ReadMaskFile(ws / "masks/q000/img_1.png").mask.pixels, in_und.pixels);
  const json manifest = ReadJson(ws / "masks/manifest.json");
  EXPECT_EQ(manifest["masks"][0]["frame"], "original (warped)");
  EXPECT_EQ(manifest["masks"][1]["frame"], "undistorted");
}

TEST(ImportMasks, WrongSizeNeedsResize) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  MaskImage half(80, 60);
  for (int y = 10; y < 20; ++y)
    for (int x = 10; x < 30; ++x) half.at(x, y) = 255;
  WriteMask(half, tmp / "m" / "q000" / "img_0.png");
  const auto before = WsSnapshot(ws);
  const std::string args = "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m");
  const ImportRun bad = Import(ws, args);
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find((tmp / "m" / "q000" / "img_0.png").string()), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("--resize"), std::string::npos) << bad.output;
  EXPECT_EQ(WsSnapshot(ws), before);
  const ImportRun ok = Import(ws, args + " --resize");
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  const MaskImage out = ReadMaskFile(ws / "masks/q000/img_0.png").mask;
  EXPECT_EQ(out.width, 160);
  EXPECT_EQ(MaskArea(out), 800u);  // 20x10 px, doubled in each direction
  EXPECT_EQ(out.at(20, 20), 255);
  EXPECT_EQ(ReadJson(ws / "masks/manifest.json")["masks"][0]["resized"], true);
}

TEST(ImportMasks, JpegArtefactsAreThresholdedWithAWarning) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  cv::Mat m = cv::Mat::zeros(120, 160, CV_8UC1);
  cv::circle(m, {60, 50}, 20, cv::Scalar(255), cv::FILLED);
  fs::create_directories(tmp / "m" / "q001");
  cv::imwrite((tmp / "m" / "q001" / "img_1.jpg").string(), m, {cv::IMWRITE_JPEG_QUALITY, 40});
  const auto r = RunCommand(Importer() + " --workspace " + Quote(ws) + " --queries " + Quote(tmp / "queries.txt") +
                           " --masks " + Quote(tmp / "m")) ;
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("thresholded"), std::string::npos) << r.output;
  const MaskImage out = ReadMaskFile(ws / "masks/q001/img_1.png").mask;
  for (uint8_t v : out.pixels) ASSERT_TRUE(v == 0 || v == 255);
  EXPECT_EQ(ReadJson(ws / "masks/manifest.json")["masks"][0]["thresholded"], true);
}

TEST(ImportMasks, EmptyMasksSkippedOrKept) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  WriteMask(MaskImage(160, 120), tmp / "m" / "q000" / "img_0.png");
  WriteMask(Disc(160, 120, 50, 50, 8), tmp / "m" / "q000" / "img_1.png");
  const std::string args = "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m");
  const auto r = RunCommand(Importer() + " --workspace " + Quote(ws) + " " + args);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("empty mask"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(ws / "masks/q000/img_0.png"));
  EXPECT_TRUE(fs::exists(ws / "masks/q000/img_1.png"));
  const ImportRun kept = Import(ws, args + " --keep-empty");
  ASSERT_EQ(kept.exit_code, 0) << kept.output;
  EXPECT_TRUE(fs::exists(ws / "masks/q000/img_0.png"));
  const json manifest = ReadJson(ws / "masks/manifest.json");
  EXPECT_EQ(manifest["masks"][0]["empty"], true);
  EXPECT_EQ(manifest["queries"]["q000"]["num_empty"], 1);
}

// Every bad input: exit 2, one line naming the file, workspace untouched.
// SfM often registers most photos, not all: a mask of a photo of the
// workspace that has no camera is skipped with one warning (a name that is
// no photo at all stays an error: "unknown image" below).
TEST(ImportMasks, MasksOfPhotosSfmDidNotRegisterAreSkippedWithOneWarning) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  fs::copy_file(ws / "images" / "img_0.png", ws / "images" / "unregistered.png");
  WriteMask(Disc(160, 120, 50, 40, 12), tmp / "m" / "q000" / "img_0.png");
  WriteMask(Disc(160, 120, 50, 40, 12), tmp / "m" / "q000" / "unregistered.png");
  WriteMask(Disc(160, 120, 50, 40, 12), tmp / "m" / "q001" / "unregistered.png");
  const ImportRun r = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "m"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("2 masks name 1 photos that SfM did not register (unregistered): skipped"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(ws / "masks/q000/unregistered.png"));
  const auto w = Workspace::Open(ws, Workspace::Mode::kReadOnly);
  EXPECT_EQ(w.Stage("masks").results["num_masks"], 1);
  EXPECT_EQ(w.Stage("masks").results["num_unregistered"], 2);
}

TEST(ImportMasks, BadInputsExitTwoNamingTheFileAndWriteNothing) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  // A previous successful import that must survive every failure.
  WriteMask(Disc(160, 120, 50, 40, 12), tmp / "good" / "q000" / "img_0.png");
  ASSERT_EQ(Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "good")).exit_code, 0);
  const auto before = WsSnapshot(ws);
  struct Case {
    std::string name;
    std::function<void(const fs::path&)> make;  // builds DIR
    std::string masks_arg;                      // relative to the case folder
    std::string expect_in_message;              // a file name or phrase
    std::string extra = "";
  };
  const MaskImage ok = Disc(160, 120, 50, 40, 12);
  std::vector<Case> cases = {
      {"unknown image",
       [&](const fs::path& d) { WriteMask(ok, d / "m/q000/img_0.png"); WriteMask(ok, d / "m/q000/nope.png"); }, "m",
       "nope.png"},
      {"unknown query id", [&](const fs::path& d) { WriteMask(ok, d / "m/q999/img_0.png"); }, "m", "q999"},
      {"wrong size", [&](const fs::path& d) { WriteMask(Disc(100, 100, 5, 5, 3), d / "m/q000/img_1.png"); }, "m",
       "img_1.png"},
      {"corrupt png",
       [&](const fs::path& d) {
         WriteMask(ok, d / "m/q000/img_0.png");
         fs::create_directories(d / "m/q001");
         WriteFileAtomic(d / "m/q001/img_2.png", "\x89PNG\r\n\x1a\n garbage");
       },
       "m", "img_2.png"},
      {"truncated png",
       [&](const fs::path& d) {
         WriteMask(ok, d / "full.png");
         const std::string b = ReadFile(d / "full.png");
         fs::create_directories(d / "m/q000");
         WriteFileAtomic(d / "m/q000/img_0.png", b.substr(0, b.size() / 2));
       },
       "m", "img_0.png"},
      {"duplicate mask",
       [&](const fs::path& d) { WriteMask(ok, d / "m/q000/img_0.png"); WriteMask(ok, d / "m/q000/img_0.bmp"); }, "m",
       "second mask"},
      {"corrupt candidates json",
       [&](const fs::path& d) { fs::create_directories(d / "c"); WriteFileAtomic(d / "c/candidates.json", "{\"entries\": [}"); },
       "c", "candidates.json"},
      {"candidate file missing",
       [&](const fs::path& d) {
         fs::create_directories(d / "c");
         WriteFileAtomic(d / "c/candidates.json",
                         R"({"format": "carf-mask-candidates", "version": 1, "entries": [{"query": "q000", "image": "img_0.png", "candidates": [{"file": "q000/img_0_0.png", "confidence": 0.5}]}]})");
       },
       "c", "img_0_0.png"},
      {"corrupt coco json", [&](const fs::path& d) { WriteFileAtomic(d / "coco.json", "[{\"image\": "); }, "coco.json",
       "coco.json"},
      {"coco unknown query",
       [&](const fs::path& d) {
         WriteFileAtomic(d / "coco.json",
                         R"([{"file_name": "img_0.png", "query_id": "zzz", "segmentation": {"size": [120, 160], "counts": [19200]}}])");
       },
       "coco.json", "zzz"},
      {"coco bad rle",
       [&](const fs::path& d) {
         WriteFileAtomic(d / "coco.json",
                         R"([{"file_name": "img_0.png", "query_id": "q000", "segmentation": {"size": [120, 160], "counts": [5, 7]}}])");
       },
       "coco.json", "coco.json: annotation 0"},
      {"coco unknown image",
       [&](const fs::path& d) {
         WriteFileAtomic(d / "coco.json",
                         R"([{"file_name": "other.jpg", "query_id": "q000", "segmentation": {"size": [120, 160], "counts": [19200]}}])");
       },
       "coco.json", "other.jpg"},
      {"corrupt reflerf frame",
       [&](const fs::path& d) {
         fs::create_directories(d / "r/json");
         fs::create_directories(d / "r/gt_mask");
         WriteFileAtomic(d / "r/json/img_0.json", "{not json");
       },
       "r", "img_0.json", "--no-queries"},
      {"bad queries file", [&](const fs::path& d) { WriteMask(ok, d / "m/q000/img_0.png"); WriteFileAtomic(d / "q.txt", "a\tx\na\ty\n"); },
       "m", "q.txt:2", "--queries q.txt"},
      {"bad max area", [&](const fs::path& d) { WriteMask(ok, d / "m/q000/img_0.png"); }, "m", "--max-area-fraction",
       "--max-area-fraction 0"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path d = tmp / ("case_" + std::to_string(&c - cases.data()));
    fs::create_directories(d);
    c.make(d);
    std::string extra = c.extra;
    if (extra.rfind("--queries q.txt", 0) == 0) extra = "--queries " + Quote(d / "q.txt");
    else if (extra == "--no-queries") extra = "";
    else extra = "--queries " + Quote(tmp / "queries.txt") + " " + extra;
    const auto r = RunCommand(Importer() + " --workspace " + Quote(ws) + " " + extra + " --masks " + Quote(d / c.masks_arg));
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find(c.expect_in_message), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_EQ(r.output.rfind("carf_import_masks: error: ", 0), 0u) << r.output;
    EXPECT_EQ(WsSnapshot(ws), before);
  }
}

TEST(ImportMasks, CocoRleAndPolygonsWithVotingOfDuplicates) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  WriteQueries(tmp / "queries.txt");
  const MaskImage a = Disc(160, 120, 50, 40, 12);
  const MaskImage a2 = Disc(160, 120, 51, 40, 12);
  const MaskImage far = Disc(160, 120, 120, 90, 10);
  auto rle = [](const MaskImage& m) {
    return json{{"size", {m.height, m.width}}, {"counts", CompressRleCounts(EncodeRleCounts(m))}};
  };
  const json doc = {
      {"images", {{{"id", 1}, {"file_name", "img_0.png"}, {"width", 160}, {"height", 120}},
                  {{"id", 2}, {"file_name", "img_1.png"}, {"width", 160}, {"height", 120}}}},
      {"categories", {{{"id", 7}, {"name", "the cube"}}}},
      {"annotations",
       {{{"image_id", 1}, {"query_id", "q000"}, {"segmentation", rle(a)}, {"score", 0.9}},
        {{"image_id", 1}, {"query_id", "q000"}, {"segmentation", rle(far)}, {"score", 0.95}},
        {{"image_id", 1}, {"query_id", "q000"}, {"segmentation", rle(a2)}, {"score", 0.6}},
        {{"image_id", 2},
         {"category_id", 7},
         {"segmentation", {{10.0, 10.0, 40.0, 10.0, 40.0, 30.0, 10.0, 30.0}}},
         {"score", 0.8}},
        {{"image_id", 2},
         {"query_id", "q001"},
         {"segmentation", {{"size", {120, 160}}, {"counts", EncodeRleCounts(a)}}}}}}};
  WriteFileAtomic(tmp / "sam.json", doc.dump());
  const ImportRun r = Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(tmp / "sam.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // Voting picked one of the agreeing pair, not the most confident outlier.
  const MaskImage q0 = ReadMaskFile(ws / "masks/q000/img_0.png").mask;
  EXPECT_EQ(q0.pixels, a.pixels);
  const MaskImage poly = ReadMaskFile(ws / "masks/q002/img_1.png").mask;  // category name = query text
  EXPECT_EQ(poly.at(25, 20), 255);
  EXPECT_EQ(poly.at(5, 5), 0);
  EXPECT_NEAR(static_cast<double>(MaskArea(poly)), 600.0, 70.0);
  EXPECT_EQ(ReadMaskFile(ws / "masks/q001/img_1.png").mask.pixels, a.pixels);  // uncompressed counts
  const json manifest = ReadJson(ws / "masks/manifest.json");
  EXPECT_EQ(manifest["source_format"], "coco");
  EXPECT_EQ(manifest["masks"][0]["chosen_candidate"], 0);
  EXPECT_EQ(manifest["masks"][0]["num_candidates"], 3);
}

TEST(ImportMasks, RefLerfFolderYieldsQueriesAndMasks) {
  TempDir tmp;
  const fs::path ws = CopyWorkspace(false, tmp / "ws");
  const fs::path d = tmp / "ramen";
  fs::create_directories(d / "json");
  WriteMask(Disc(160, 120, 40, 40, 10), d / "gt_mask/bowl_img_0.png");
  WriteMask(Disc(160, 120, 90, 60, 10), d / "gt_mask/egg_img_0.png");
  WriteMask(Disc(160, 120, 42, 41, 10), d / "gt_mask/bowl_img_1.png");
  WriteFileAtomic(d / "json/img_0.json", json{{"object",
      {{{"category", "bowl"}, {"segmentation", "bowl_img_0.png"}, {"sentence", {"the bowl of ramen", "a white bowl"}}},
       {{"category", "egg"}, {"segmentation", "egg_img_0.png"}, {"sentence", {"the boiled egg"}}}}}}.dump());
  WriteFileAtomic(d / "json/img_1.json", json{{"object",
      {{{"category", "bowl"}, {"segmentation", "bowl_img_1.png"}, {"sentence", {"the bowl of ramen"}}}}}}.dump());
  const ImportRun r = Import(ws, "--masks " + Quote(d));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json q = ReadJson(ws / "queries.json");
  ASSERT_EQ(q["queries"].size(), 3u);
  EXPECT_EQ(q["queries"][0]["text"], "the bowl of ramen");
  EXPECT_EQ(q["queries"][0]["object"], "bowl");
  EXPECT_EQ(q["queries"][2]["object"], "egg");
  EXPECT_TRUE(fs::exists(ws / "masks/q000/img_0.png"));
  EXPECT_TRUE(fs::exists(ws / "masks/q000/img_1.png"));
  EXPECT_TRUE(fs::exists(ws / "masks/q001/img_0.png"));
  EXPECT_TRUE(fs::exists(ws / "masks/q002/img_0.png"));
  EXPECT_EQ(ReadJson(ws / "masks/manifest.json")["queries"]["q000"]["num_views"], 2);
  // --queries does not go with reflerf.
  WriteQueries(tmp / "queries.txt");
  EXPECT_EQ(Import(ws, "--queries " + Quote(tmp / "queries.txt") + " --masks " + Quote(d)).exit_code, 2);
}

// The synthetic scene: its masks/ (png) and masks_candidates/ (candidates)
// layouts, and voting against the recorded candidate origins.
TEST(ImportMasks, SyntheticSceneMasksAndCandidates) {
  TempDir tmp;
  const fs::path scene = tmp / "scene";
  auto r = RunCommand(Quote(BinDir() / "carf_synth") + " -q --seed 5 --out " + Quote(scene) +
                      " --views 8 --width 96 --height 72 --candidates 3 --shadow-samples 1 --format png");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::create_directories(tmp / "proj/sparse");
  fs::copy(scene / "images", tmp / "proj/images", fs::copy_options::recursive);
  fs::copy(scene / "ground_truth/sparse", tmp / "proj/sparse/0", fs::copy_options::recursive);
  r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "proj") + " --workspace " + Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path ws = tmp / "ws";
  const std::string q = "--queries " + Quote(scene / "queries.txt");
  // png layout: every scene mask arrives unchanged (PINHOLE, same size).
  const ImportRun png = Import(ws, q + " --masks " + Quote(scene / "masks"));
  ASSERT_EQ(png.exit_code, 0) << png.output;
  size_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(scene / "masks")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), scene / "masks");
    const MaskImage src = ReadMaskFile(e.path()).mask;
    if (MaskArea(src) == 0) continue;  // skipped with a warning
    EXPECT_EQ(ReadMaskFile(ws / "masks" / rel).mask.pixels, src.pixels) << rel;
    ++n;
  }
  EXPECT_GT(n, 20u);
  // candidates layout, detected automatically.
  const ImportRun cand = Import(ws, q + " --masks " + Quote(scene / "masks_candidates"));
  ASSERT_EQ(cand.exit_code, 0) << cand.output;
  const json manifest = ReadJson(ws / "masks/manifest.json");
  EXPECT_EQ(manifest["source_format"], "candidates");
  const json origins = ReadJson(scene / "ground_truth/candidate_origins.json");
  size_t target = 0, total = 0;
  for (const json& m : manifest["masks"]) {
    const std::string kind = origins[m["query"].get<std::string>()][m["image"].get<std::string>()]
                                 [m["chosen_candidate"].get<size_t>()];
    target += kind == "target" || kind == "target_variant";
    ++total;
  }
  ASSERT_GT(total, 20u);
  EXPECT_GE(static_cast<double>(target) / total, 0.9) << target << "/" << total;
}

}  // namespace
}  // namespace carf::masks
