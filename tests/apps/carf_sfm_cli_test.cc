// carf_sfm end to end, on small synthetic inputs: bad input handling and the
// import of existing COLMAP projects (no SfM run, so these are fast).
#include <gtest/gtest.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/workspace.h"
#include "sfm_test_util.h"

namespace carf::testing {
namespace {

using colmap::CameraModelId;
using colmap::ModelFormat;

struct Case {
  std::string name;
  std::function<std::string(const fs::path& tmp)> make_args;  // prepares inputs, returns args
  int exit_code;
  std::string message;  // must appear in the error line
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class SfmBadInput : public ::testing::TestWithParam<Case> {};

TEST_P(SfmBadInput, ExitsWithOneLineErrorAndLeavesWorkspaceIntact) {
  const Case& c = GetParam();
  TempDir tmp;
  const fs::path ws = tmp / "ws";
  MakeExistingWorkspace(ws);
  const auto before = Snapshot(ws);
  const auto result = RunCommand(CarfSfm() + " -q " + c.make_args(tmp.path()) + " --workspace " + Quote(ws));
  EXPECT_EQ(result.exit_code, c.exit_code) << result.output;
  EXPECT_NE(result.output.find(c.message), std::string::npos) << result.output;
  EXPECT_EQ(result.output.find("carf_sfm: error: "), 0u) << result.output;
  // One line: the error and nothing else.
  EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << result.output;
  EXPECT_EQ(Snapshot(ws), before);
}

void WriteImages(const fs::path& dir, int n) {
  for (int i = 0; i < n; ++i) WriteNoiseImage(dir / ("im" + std::to_string(i) + ".png"), 64, 48, i);
}

INSTANTIATE_TEST_SUITE_P(
    Cases, SfmBadInput,
    ::testing::Values(
        Case{"missing_folder", [](const fs::path& t) { return "--images " + Quote(t / "nope"); }, 2,
             "does not exist"},
        Case{"empty_folder",
             [](const fs::path& t) {
               fs::create_directories(t / "empty");
               WriteFileAtomic(t / "empty" / "readme.txt", "no images here");
               return "--images " + Quote(t / "empty");
             },
             2, "holds no images"},
        Case{"one_image",
             [](const fs::path& t) {
               WriteImages(t / "one", 1);
               return "--images " + Quote(t / "one");
             },
             2, "at least 2"},
        Case{"corrupt_image",
             [](const fs::path& t) {
               WriteImages(t / "imgs", 3);
               WriteFileAtomic(t / "imgs" / "broken.jpg", "\xff\xd8\xff garbage");
               return "--images " + Quote(t / "imgs");
             },
             2, "broken.jpg"},
        Case{"unknown_camera_model",
             [](const fs::path& t) {
               WriteImages(t / "imgs", 2);
               return "--images " + Quote(t / "imgs") + " --camera-model FANCY";
             },
             2, "unknown camera model 'FANCY'"},
        Case{"wrong_param_count",
             [](const fs::path& t) {
               WriteImages(t / "imgs", 2);
               return "--images " + Quote(t / "imgs") + " --camera-model PINHOLE --camera-params 500,320,240";
             },
             2, "needs 4"},
        Case{"fix_without_params",
             [](const fs::path& t) {
               WriteImages(t / "imgs", 2);
               return "--images " + Quote(t / "imgs") + " --fix-intrinsics";
             },
             2, "--fix-intrinsics needs --camera-params"},
        Case{"no_source", [](const fs::path&) { return std::string(); }, 2, "give --images"},
        Case{"unknown_flag", [](const fs::path&) { return std::string("--frobnicate"); }, 2, "frobnicate"},
        Case{"model_missing_camera",
             [](const fs::path& t) {
               auto rec = MakeProject(t / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kText,
                                      "sparse/0");
               rec.images.begin()->second.camera_id = 7;
               colmap::WriteReconstruction(rec, t / "proj" / "sparse" / "0", ModelFormat::kText);
               return "--colmap-workspace " + Quote(t / "proj");
             },
             2, "references camera 7"},
        Case{"truncated_bin",
             [](const fs::path& t) {
               MakeProject(t / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0");
               const fs::path f = t / "proj" / "sparse" / "0" / "images.bin";
               const std::string bytes = ReadFile(f);
               WriteFileAtomic(f, bytes.substr(0, bytes.size() - 13));
               return "--colmap-workspace " + Quote(t / "proj");
             },
             2, "images.bin: truncated"},
        Case{"no_model",
             [](const fs::path& t) {
               WriteImages(t / "proj" / "images", 2);
               return "--colmap-workspace " + Quote(t / "proj");
             },
             2, "no COLMAP model"},
        Case{"model_image_missing",
             [](const fs::path& t) {
               MakeProject(t / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0");
               fs::remove(t / "proj" / "images" / "img_1.png");
               return "--colmap-workspace " + Quote(t / "proj");
             },
             2, "'img_1.png' of the model is missing"},
        Case{"model_image_wrong_size",
             [](const fs::path& t) {
               MakeProject(t / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0");
               WriteNoiseImage(t / "proj" / "images" / "img_2.png", 100, 100, 1);
               return "--colmap-workspace " + Quote(t / "proj");
             },
             2, "is 100x100 but its camera 1 is 160x120"}),
    [](const ::testing::TestParamInfo<Case>& info) { return info.param.name; });

TEST(SfmCli, RefusesToWriteIntoAForeignFolder) {
  TempDir tmp;
  WriteImages(tmp / "imgs", 2);
  WriteFileAtomic(tmp / "mine" / "notes.txt", "user data");
  const auto before = Snapshot(tmp / "mine");
  const auto r = RunCommand(CarfSfm() + " --images " + Quote(tmp / "imgs") + " --workspace " + Quote(tmp / "mine"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("not a CaRF workspace"), std::string::npos) << r.output;
  EXPECT_EQ(Snapshot(tmp / "mine"), before);
}

TEST(SfmCli, RefusesALockedWorkspace) {
  TempDir tmp;
  MakeProject(tmp / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0");
  Workspace holder = Workspace::Open(tmp / "ws", Workspace::Mode::kCreate);  // a running stage
  const auto r = RunCommand(CarfSfm() + " --colmap-workspace " + Quote(tmp / "proj") + " --workspace " + Quote(tmp / "ws"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("in use by another stage"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(tmp / "ws" / "colmap"));
}

// Photos of unrelated random noise: SIFT finds features but no pair verifies,
// so the mapper cannot initialise. Deterministic, and fast at this size.
TEST(SfmCli, MapperThatRegistersNothingExitsOne) {
  TempDir tmp;
  for (int i = 0; i < 3; ++i) WriteNoiseImage(tmp / "noise" / ("n" + std::to_string(i) + ".png"), 160, 120, 40 + i);
  MakeExistingWorkspace(tmp / "ws");
  auto before = Snapshot(tmp / "ws");
  const auto r = RunCommand(CarfSfm() + " -q --images " + Quote(tmp / "noise") + " --workspace " + Quote(tmp / "ws"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("carf_sfm: error: COLMAP's mapper registered no images of 3"), std::string::npos) << r.output;
  // The previous results are intact; only the manifest records the failed attempt.
  auto after = Snapshot(tmp / "ws");
  for (auto* m : {&before, &after}) {
    m->erase("workspace.json");
    m->erase(".carf.lock");
  }
  EXPECT_EQ(after, before);
  EXPECT_FALSE(fs::exists(tmp / "ws" / ".staging"));
  const auto ws = Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly);
  EXPECT_EQ(ws.Stage("sfm").status, StageStatus::kDone);
  EXPECT_NE(ws.manifest()["stages"]["sfm"]["last_failure"]["message"].get<std::string>().find("registered no images"),
            std::string::npos);
}

TEST(SfmCli, HelpExitsZero) {
  const auto r = RunCommand(CarfSfm() + " --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("--colmap-workspace"), std::string::npos);
}

colmap::Reconstruction ReadWs(const fs::path& ws, const std::string& sub) { return colmap::ReadReconstruction(ws / sub); }

TEST(SfmImport, DistortedTextProjectIsUndistortedByColmap) {
  TempDir tmp;
  const auto rec = MakeProject(tmp / "proj", CameraModelId::kOpenCV, {120, 118, 80, 60, 0.05, -0.01, 0.001, 0.002},
                               ModelFormat::kText, "sparse/0");
  const auto r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "proj") + " --workspace " + Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("import: 3/3 images registered, 20 points"), std::string::npos) << r.output;
  // The sparse model is ours in binary, identical to the input.
  const auto sparse = ReadWs(tmp / "ws", "colmap/sparse/0");
  EXPECT_EQ(colmap::DetectModelFormat(tmp / "ws" / "colmap" / "sparse" / "0"), ModelFormat::kBinary);
  EXPECT_EQ(sparse.images.size(), 3u);
  EXPECT_EQ(sparse.cameras.at(1).params, rec.cameras.at(1).params);
  // The undistorted model is PINHOLE, with an image per registered image.
  const auto und = ReadWs(tmp / "ws", "colmap/undistorted/sparse");
  for (const auto& [id, cam] : und.cameras) EXPECT_EQ(cam.model_id, CameraModelId::kPinhole);
  for (const auto& [id, im] : und.images) {
    EXPECT_TRUE(fs::exists(tmp / "ws" / "colmap" / "undistorted" / "images" / im.name)) << im.name;
  }
  EXPECT_TRUE(fs::exists(tmp / "ws" / "images" / "img_0.png"));
  const auto ws = Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly);
  const auto stage = ws.Stage("sfm");
  EXPECT_EQ(stage.status, StageStatus::kDone);
  EXPECT_EQ(stage.results["mode"], "import");
  EXPECT_EQ(stage.results["undistorted_by_colmap"], true);
  // Observations are exact projections: the recorded error is ~0.
  EXPECT_LT(stage.results["mean_reprojection_error_px"].get<double>(), 1e-6);
  EXPECT_FALSE(fs::exists(tmp / "ws" / ".staging"));
}

TEST(SfmImport, PinholeBinaryProjectIsLinkedWithoutResampling) {
  TempDir tmp;
  MakeProject(tmp / "proj", CameraModelId::kSimplePinhole, {100, 80, 60}, ModelFormat::kBinary, "sparse/0");
  const auto r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "proj") + " --workspace " + Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto und = ReadWs(tmp / "ws", "colmap/undistorted/sparse");
  ASSERT_EQ(und.cameras.size(), 1u);
  const auto& cam = und.cameras.at(1);
  EXPECT_EQ(cam.model_id, CameraModelId::kPinhole);
  EXPECT_EQ(cam.params, (std::vector<double>{100, 100, 80, 60}));
  // Same pixels as the input (linked or copied, not re-encoded).
  EXPECT_EQ(FingerprintFile(tmp / "ws" / "colmap" / "undistorted" / "images" / "img_1.png"),
            FingerprintFile(tmp / "proj" / "images" / "img_1.png"));
  const auto ws = Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly);
  EXPECT_EQ(ws.Stage("sfm").results["undistorted_by_colmap"], false);
}

TEST(SfmImport, ModelFolderGivenDirectlyWithSeparateImages) {
  TempDir tmp;
  MakeProject(tmp / "proj", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kText, "model");
  const auto r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "proj" / "model") + " --colmap-images " +
                            Quote(tmp / "proj" / "images") + " --workspace " + Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(ReadWs(tmp / "ws", "colmap/sparse/0").images.size(), 3u);
}

TEST(SfmImport, SecondRunIsUpToDateUnlessForced) {
  TempDir tmp;
  MakeProject(tmp / "a", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0", 3);
  const std::string cmd = CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "a") + " -w " + Quote(tmp / "ws");
  ASSERT_EQ(RunCommand(cmd).exit_code, 0);
  const auto again = RunCommand(cmd);
  EXPECT_EQ(again.exit_code, 0);
  EXPECT_NE(again.output.find("import (up to date): 3/3"), std::string::npos) << again.output;
  const auto forced = RunCommand(cmd + " --force");
  EXPECT_EQ(forced.exit_code, 0);
  EXPECT_NE(forced.output.find("import: 3/3"), std::string::npos) << forced.output;
  // A changed input image invalidates the record.
  WriteNoiseImage(tmp / "a" / "images" / "img_0.png", 160, 120, 999);
  EXPECT_NE(RunCommand(cmd).output.find("import: 3/3"), std::string::npos);
}

TEST(SfmImport, ReimportReplacesPreviousResults) {
  TempDir tmp;
  MakeProject(tmp / "a", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0", 3);
  MakeProject(tmp / "b", CameraModelId::kPinhole, {100, 100, 80, 60}, ModelFormat::kBinary, "sparse/0", 4);
  ASSERT_EQ(RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "a") + " -w " + Quote(tmp / "ws")).exit_code, 0);
  ASSERT_EQ(RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(tmp / "b") + " -w " + Quote(tmp / "ws")).exit_code, 0);
  EXPECT_EQ(ReadWs(tmp / "ws", "colmap/sparse/0").images.size(), 4u);
  EXPECT_EQ(ReadWs(tmp / "ws", "colmap/undistorted/sparse").images.size(), 4u);
}

}  // namespace
}  // namespace carf::testing
