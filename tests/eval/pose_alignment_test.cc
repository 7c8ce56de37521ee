// The robust Sim(3) fit recovers a known similarity between two sets of
// cameras, ignores a few gross outliers (where plain Umeyama would not) and
// reports the per-image errors that were put in.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include <Eigen/Geometry>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/eval/pose_alignment.h"
#include "testing/test_util.h"

namespace carf::eval {
namespace {

// Reference cameras on a ring looking inwards; the estimate is the same rig
// in another frame: X_est = (R^T (X_ref - t)) / s.
struct Rig {
  std::vector<CameraPose> reference, estimated;
  double s = 2.5;
  Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Eigen::Vector3d t = Eigen::Vector3d(1.0, -2.0, 0.5);
};

Rig MakeRig(int n) {
  Rig rig;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Eigen::Vector3d c(4 * std::cos(a), 0.5 * std::sin(3 * a), 4 * std::sin(a));
    const Eigen::Vector3d z = (-c).normalized(), x = Eigen::Vector3d::UnitY().cross(z).normalized(), y = z.cross(x);
    CameraPose ref;
    ref.name = "img_" + std::to_string(i) + ".jpg";
    ref.cam_from_world_rotation.row(0) = x;
    ref.cam_from_world_rotation.row(1) = y;
    ref.cam_from_world_rotation.row(2) = z;
    ref.cam_from_world_translation = -ref.cam_from_world_rotation * c;
    rig.reference.push_back(ref);
    // World-to-camera of the estimate: x_cam = R_ref (s R X_est + t) + t_ref.
    CameraPose est = ref;
    est.cam_from_world_rotation = ref.cam_from_world_rotation * rig.R;
    est.cam_from_world_translation = (ref.cam_from_world_rotation * rig.t + ref.cam_from_world_translation) / rig.s;
    // Scale: the camera frame must stay metric-free, so divide the whole pose by s.
    rig.estimated.push_back(est);
  }
  return rig;
}

TEST(PoseAlignment, RecoversAKnownSimilarity) {
  const Rig rig = MakeRig(12);
  const PoseAlignment a = AlignPoses(rig.estimated, rig.reference, {});
  EXPECT_NEAR(a.scale, rig.s, 1e-6);
  EXPECT_LT((a.rotation - rig.R).norm(), 1e-6);
  EXPECT_LT((a.translation - rig.t).norm(), 1e-5);
  EXPECT_EQ(a.images.size(), 12u);
  EXPECT_DOUBLE_EQ(a.registered_fraction(), 1.0);
  EXPECT_LT(a.median_rotation_deg, 1e-4);
  EXPECT_LT(a.median_position, 1e-5);
}

TEST(PoseAlignment, RobustToOutliersAndReportsTheirErrors) {
  Rig rig = MakeRig(20);
  // Two cameras badly wrong: moved by 3 units (estimate frame) and turned by 30 degrees.
  for (int i : {3, 11}) {
    CameraPose& e = rig.estimated[static_cast<size_t>(i)];
    const Eigen::Vector3d c = e.Centre() + Eigen::Vector3d(3, 0, 0);
    e.cam_from_world_rotation = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitY()).toRotationMatrix() * e.cam_from_world_rotation;
    e.cam_from_world_translation = -e.cam_from_world_rotation * c;
  }
  // One reference image the reconstruction lacks; one matched by stem only.
  rig.estimated.pop_back();
  rig.estimated[0].name = "img_0.png";
  for (RobustLoss loss : {RobustLoss::kHuber, RobustLoss::kCauchy}) {
    PoseAlignmentOptions o;
    o.loss = loss;
    const PoseAlignment a = AlignPoses(rig.estimated, rig.reference, o);
    EXPECT_NEAR(a.scale, rig.s, 0.02 * rig.s);
    EXPECT_LT(Eigen::AngleAxisd(a.rotation * rig.R.transpose()).angle(), 0.01);
    ASSERT_EQ(a.images.size(), 19u);
    EXPECT_EQ(a.unregistered, std::vector<std::string>{"img_19.jpg"});
    EXPECT_NEAR(a.registered_fraction(), 19.0 / 20.0, 1e-12);
    EXPECT_LT(a.median_rotation_deg, 0.5);
    std::cout << (loss == RobustLoss::kHuber ? "huber" : "cauchy") << ": median position error " << a.median_position_rel
              << " of the extent, median rotation error " << a.median_rotation_deg << " deg\n";
    EXPECT_LT(a.median_position_rel, loss == RobustLoss::kHuber ? 0.02 : 0.002);
    // The outliers carry their errors: 30 degrees, 3 units x scale.
    EXPECT_NEAR(a.images[3].rotation_deg, 30.0, 1.0);
    EXPECT_NEAR(a.images[11].position, 3 * rig.s, 0.3 * rig.s);
  }
  // Without a robust loss (a Huber scale far above every residual: least
  // squares) the two outliers drag every camera.
  PoseAlignmentOptions plain;
  plain.loss_scale = 1e6;
  const PoseAlignment ls = AlignPoses(rig.estimated, rig.reference, plain);
  PoseAlignmentOptions cauchy;
  cauchy.loss = RobustLoss::kCauchy;
  EXPECT_GT(ls.median_position_rel, 10 * AlignPoses(rig.estimated, rig.reference, cauchy).median_position_rel);
}

TEST(PoseAlignment, TooFewMatchesOrDegenerateCentresAreRefused) {
  const Rig rig = MakeRig(6);
  EXPECT_THROW(AlignPoses({rig.estimated[0], rig.estimated[1]}, rig.reference, {}), InputError);
  std::vector<CameraPose> same = rig.reference;
  for (CameraPose& p : same) p.cam_from_world_translation = Eigen::Vector3d::Zero();
  EXPECT_THROW(AlignPoses(same, same, {}), InputError);
}

TEST(PoseAlignment, ReadsModelsWrittenAsText) {
  carf::testing::TempDir dir;
  const Rig rig = MakeRig(8);
  colmap::Reconstruction model;
  model.cameras.emplace(1, colmap::Camera::Pinhole(1, 64, 48, 50, 50, 32, 24));
  for (size_t i = 0; i < rig.reference.size(); ++i) {
    colmap::Image im;
    im.image_id = static_cast<colmap::image_t>(i + 1);
    im.camera_id = 1;
    im.name = rig.reference[i].name;
    im.cam_from_world_rotation = Eigen::Quaterniond(rig.reference[i].cam_from_world_rotation);
    im.cam_from_world_translation = rig.reference[i].cam_from_world_translation;
    model.images.emplace(im.image_id, im);
  }
  colmap::WriteReconstruction(model, dir.path(), colmap::ModelFormat::kText);
  const std::vector<CameraPose> poses = ReadModelPoses(dir.path());
  ASSERT_EQ(poses.size(), 8u);
  const PoseAlignment a = AlignPoses(poses, rig.reference, {});
  EXPECT_NEAR(a.scale, 1.0, 1e-9);
  EXPECT_LT(a.median_rotation_deg, 1e-4);
  EXPECT_THROW(ReadModelPoses(dir.path() / "missing"), InputError);
}

}  // namespace
}  // namespace carf::eval
