// carf_sfm on real photo sets (skipped when ../shared/data/real is absent).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "carf/colmap/colmap_cli.h"
#include "carf/colmap/database.h"
#include "carf/colmap/reconstruction_io.h"
#include "carf/core/files.h"
#include "carf/core/workspace.h"
#include "carf/eval/pose_alignment.h"
#include "sfm_test_util.h"

namespace carf::testing {
namespace {

class SceauxCastle : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data_ = RealDataDir("sceaux_castle");
    if (data_.empty()) return;
    tmp_ = new TempDir();
    result_ = RunCommand(CarfSfm() + " -q --images " + Quote(data_ / "images") + " --workspace " + Quote(ws()));
  }
  static void TearDownTestSuite() {
    delete tmp_;
    tmp_ = nullptr;
  }
  void SetUp() override {
    if (data_.empty()) GTEST_SKIP() << "shared/data/real/sceaux_castle not available";
  }
  static fs::path ws() { return tmp_->path() / "ws"; }
  static inline fs::path data_;
  static inline TempDir* tmp_ = nullptr;
  static inline CommandResult result_;
};

TEST_F(SceauxCastle, AllElevenImagesRegister) {
  ASSERT_EQ(result_.exit_code, 0) << result_.output;
  EXPECT_NE(result_.output.find("sfm: 11/11 images registered"), std::string::npos) << result_.output;
  const auto rec = colmap::ReadReconstruction(ws() / "colmap" / "sparse" / "0");
  EXPECT_EQ(rec.images.size(), 11u);
  EXPECT_GT(rec.points3D.size(), 2000u);
  const auto workspace = Workspace::Open(ws(), Workspace::Mode::kReadOnly);
  const auto stage = workspace.Stage("sfm");
  EXPECT_EQ(stage.results["num_registered_images"], 11);
  const double err = stage.results["mean_reprojection_error_px"];
  EXPECT_GT(err, 0.05);
  EXPECT_LT(err, 1.0);
  EXPECT_NEAR(err, rec.MeanReprojectionError(), 1e-9);
  EXPECT_FALSE(stage.inputs["images"].get<std::string>().empty());
}

TEST_F(SceauxCastle, UndistortedModelIsPinholeWithImages) {
  ASSERT_EQ(result_.exit_code, 0);
  const auto und = colmap::ReadReconstruction(ws() / "colmap" / "undistorted" / "sparse");
  EXPECT_EQ(und.images.size(), 11u);
  for (const auto& [id, cam] : und.cameras) EXPECT_EQ(cam.model_id, colmap::CameraModelId::kPinhole);
  for (const auto& [id, im] : und.images) {
    const auto info = cv::imread((ws() / "colmap" / "undistorted" / "images" / im.name).string());
    ASSERT_FALSE(info.empty()) << im.name;
    EXPECT_EQ(static_cast<uint64_t>(info.cols), und.cameras.at(im.camera_id).width);
    EXPECT_EQ(static_cast<uint64_t>(info.rows), und.cameras.at(im.camera_id).height);
  }
}

TEST_F(SceauxCastle, DatabaseWrittenByColmapReads) {
  ASSERT_EQ(result_.exit_code, 0);
  colmap::Database db(ws() / "colmap" / "database.db", colmap::Database::Mode::kReadOnly);
  const auto images = db.ReadImages();
  ASSERT_EQ(images.size(), 11u);
  const auto rec = colmap::ReadReconstruction(ws() / "colmap" / "sparse" / "0");
  for (const auto& im : images) {
    const colmap::Image* reg = rec.FindImageByName(im.name);
    ASSERT_NE(reg, nullptr) << im.name;
    EXPECT_EQ(reg->image_id, im.image_id);
    EXPECT_EQ(static_cast<int>(reg->points2D.size()), db.NumKeypoints(im.image_id)) << im.name;
  }
  // COLMAP shares one camera among images with identical EXIF intrinsics.
  const auto cameras = db.ReadCameras();
  ASSERT_GE(cameras.size(), 1u);
  for (const auto& im : images) {
    EXPECT_TRUE(std::any_of(cameras.begin(), cameras.end(), [&](const auto& c) { return c.camera_id == im.camera_id; }))
        << im.name;
  }
  const auto tvg = db.ReadTwoViewGeometries();
  EXPECT_GE(tvg.size(), 10u);
  int verified = 0;
  for (const auto& g : tvg) {
    EXPECT_LT(g.image_id1, g.image_id2);
    if (g.num_inliers >= 15) ++verified;
  }
  EXPECT_GE(verified, 10);
}

TEST_F(SceauxCastle, ColmapModelConverterAgreesWithOurReader) {
  ASSERT_EQ(result_.exit_code, 0);
  const fs::path txt = tmp_->path() / "as_txt";
  fs::create_directories(txt);
  colmap::ColmapCli().RunChecked("model_converter", {"--input_path", (ws() / "colmap" / "sparse" / "0").string(),
                                                     "--output_path", txt.string(), "--output_type", "TXT"});
  const auto from_bin = colmap::ReadReconstruction(ws() / "colmap" / "sparse" / "0");
  const auto from_txt = colmap::ReadReconstruction(txt);
  ASSERT_EQ(from_bin.images.size(), from_txt.images.size());
  ASSERT_EQ(from_bin.points3D.size(), from_txt.points3D.size());
  for (const auto& [id, p] : from_bin.points3D) {
    const auto& q = from_txt.points3D.at(id);
    EXPECT_LT((p.xyz - q.xyz).norm(), 1e-9 * (1 + p.xyz.norm()));
    ASSERT_EQ(p.track.size(), q.track.size());
  }
  EXPECT_NEAR(from_bin.MeanReprojectionError(), from_txt.MeanReprojectionError(), 1e-9);
}

TEST_F(SceauxCastle, ImportOfTheResultingColmapProject) {
  ASSERT_EQ(result_.exit_code, 0);
  const fs::path ws2 = tmp_->path() / "ws_import";
  const auto r = RunCommand(CarfSfm() + " -q --colmap-workspace " + Quote(ws() / "colmap") + " --colmap-images " +
                            Quote(ws() / "images") + " --workspace " + Quote(ws2));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("import: 11/11 images registered"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(ws2 / "colmap" / "database.db"));
  const auto und = colmap::ReadReconstruction(ws2 / "colmap" / "undistorted" / "sparse");
  EXPECT_EQ(und.images.size(), 11u);
}

// Ground-truth camera centres of the Middlebury templeRing frames.
std::map<std::string, Eigen::Vector3d> ReadTempleCentres(const fs::path& par) {
  std::ifstream in(par);
  int n = 0;
  in >> n;
  std::map<std::string, Eigen::Vector3d> centres;
  for (int i = 0; i < n; ++i) {
    std::string name;
    double k[9], r[9], t[3];
    in >> name;
    for (double& v : k) in >> v;
    for (double& v : r) in >> v;
    for (double& v : t) in >> v;
    Eigen::Matrix3d R;
    R << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
    centres[name] = -R.transpose() * Eigen::Vector3d(t[0], t[1], t[2]);
  }
  return centres;
}

TEST(TempleRing, CameraCentresMatchGroundTruthAfterSimilarity) {
  const fs::path data = RealDataDir("temple_ring");
  if (data.empty()) GTEST_SKIP() << "shared/data/real/temple_ring not available";
  TempDir tmp;
  const auto r = RunCommand(CarfSfm() + " -q --single-camera --images " + Quote(data / "images") + " --workspace " +
                            Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rec = colmap::ReadReconstruction(tmp / "ws" / "colmap" / "sparse" / "0");
  const auto gt = ReadTempleCentres(data / "templeR_par.txt");
  ASSERT_EQ(rec.images.size(), 19u);
  Eigen::Matrix3Xd src(3, rec.images.size()), dst(3, rec.images.size());
  int k = 0;
  for (const auto& [id, im] : rec.images) {
    ASSERT_TRUE(gt.count(im.name)) << im.name;
    src.col(k) = im.ProjectionCenter();
    dst.col(k) = gt.at(im.name);
    ++k;
  }
  const Eigen::Matrix4d sim = Eigen::umeyama(src, dst, true);
  const double scale = sim.block<3, 3>(0, 0).col(0).norm();
  // Relative error of every pairwise centre distance after the similarity.
  // Measured with COLMAP 3.8 on 2 cores: mean 0.42%, median 0.30%, worst 2.2%
  // (the worst pairs are neighbouring frames, whose short baselines magnify
  // sub-millimetre errors). The criterion (< 2%) is applied to the mean; the
  // worst pair is bounded at 5%.
  double worst = 0, sum = 0;
  int pairs = 0;
  for (int i = 0; i < k; ++i) {
    for (int j = i + 1; j < k; ++j) {
      const double d_gt = (dst.col(i) - dst.col(j)).norm();
      const double d_rec = scale * (src.col(i) - src.col(j)).norm();
      const double rel = std::abs(d_rec - d_gt) / d_gt;
      worst = std::max(worst, rel);
      sum += rel;
      ++pairs;
    }
  }
  const double mean = sum / pairs;
  RecordProperty("mean_relative_distance_error", std::to_string(mean));
  RecordProperty("worst_relative_distance_error", std::to_string(worst));
  EXPECT_LT(mean, 0.02);
  EXPECT_LT(worst, 0.05);

  // The same workspace through carf_eval against the published poses, as a user checks a new SfM setting.
  const auto e = RunCommand(Quote(BinDir() / "carf_eval") + " -q -w " + Quote(tmp / "ws") + " --reference-poses " +
                            Quote(data / "reference_poses"));
  ASSERT_EQ(e.exit_code, 0) << e.output;
  EXPECT_NE(e.output.find("poses: 19 of 19 registered"), std::string::npos) << e.output;
  const nlohmann::json poses = nlohmann::json::parse(ReadFile(tmp / "ws" / "eval" / "summary.json"))["poses"];
  RecordProperty("median_rotation_error_deg", std::to_string(poses["median_rotation_deg"].get<double>()));
  RecordProperty("median_position_error_rel", std::to_string(poses["median_position_rel"].get<double>()));
  EXPECT_LT(poses["median_rotation_deg"].get<double>(), 1.0);
  EXPECT_LT(poses["median_position_rel"].get<double>(), 0.01);
}

// lund_street is a forward walk with little baseline. COLMAP 3.8's mapper is
// randomised (RANSAC) and on this set sometimes finds no initial pair (exit 1)
// and sometimes registers part of the walk (13-14 of 29 seen). Both outcomes
// must be handled cleanly: a warning and the partial model, or a one-line error
// with the previous workspace content intact. (The deterministic "registers
// nothing" case is SfmCli.MapperThatRegistersNothingExitsOne.)
TEST(LundStreet, WeakBaselineGivesPartialModelOrCleanFailure) {
  const fs::path data = RealDataDir("lund_street");
  if (data.empty()) GTEST_SKIP() << "shared/data/real/lund_street not available";
  TempDir tmp;
  MakeExistingWorkspace(tmp / "ws");
  const auto before = Snapshot(tmp / "ws");
  const auto r = RunCommand(CarfSfm() + " -q --images " + Quote(data / "images") + " --workspace " + Quote(tmp / "ws"));
  const auto ws = Workspace::Open(tmp / "ws", Workspace::Mode::kReadOnly);
  if (r.exit_code == 0) {
    EXPECT_NE(r.output.find("of 29 images registered"), std::string::npos) << r.output;  // the warning
    const auto rec = colmap::ReadReconstruction(tmp / "ws" / "colmap" / "sparse" / "0");
    EXPECT_GE(rec.images.size(), 2u);
    EXPECT_LT(rec.images.size(), 29u);
    EXPECT_EQ(ws.Stage("sfm").results["num_registered_images"].get<int>(), static_cast<int>(rec.images.size()));
  } else {
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("registered no images"), std::string::npos) << r.output;
    auto after = Snapshot(tmp / "ws");
    after.erase("workspace.json");
    after.erase(".carf.lock");
    auto expected = before;
    expected.erase("workspace.json");
    EXPECT_EQ(after, expected);
    EXPECT_EQ(ws.Stage("sfm").status, StageStatus::kDone);
    EXPECT_TRUE(ws.manifest()["stages"]["sfm"].contains("last_failure"));
  }
}

}  // namespace
}  // namespace carf::testing

namespace carf::testing {
namespace {

// The committed synthetic sample: every view registers and the recovered
// camera centres match the renderer's true cameras up to a similarity.
TEST(SampleScene, AllViewsRegisterAndMatchTrueCameras) {
  const fs::path scene = SourceDir() / "sample_data" / "tabletop";
  ASSERT_TRUE(fs::is_directory(scene / "images")) << scene;
  TempDir tmp;
  const auto r = RunCommand(CarfSfm() + " -q --single-camera --images " + Quote(scene / "images") + " --workspace " +
                            Quote(tmp / "ws"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto truth = colmap::ReadReconstruction(scene / "ground_truth" / "sparse");
  const auto rec = colmap::ReadReconstruction(tmp / "ws" / "colmap" / "sparse" / "0");
  EXPECT_EQ(rec.images.size(), truth.images.size()) << r.output;
  // The pose check users run (carf_eval --reference-poses): a robust similarity, then per-image errors.
  const eval::PoseAlignment a = eval::AlignPoses(eval::ReadModelPoses(tmp / "ws" / "colmap" / "sparse" / "0"),
                                                 eval::ReadModelPoses(scene / "ground_truth" / "sparse"), {});
  double worst = 0;
  for (const eval::ImagePoseError& e : a.images) worst = std::max(worst, e.position_rel);
  RecordProperty("worst_centre_error_over_extent", std::to_string(worst));
  RecordProperty("median_rotation_error_deg", std::to_string(a.median_rotation_deg));
  EXPECT_DOUBLE_EQ(a.registered_fraction(), 1.0);
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(a.median_rotation_deg, 0.5);
}

}  // namespace
}  // namespace carf::testing
