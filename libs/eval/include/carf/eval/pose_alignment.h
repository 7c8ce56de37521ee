// Pose accuracy of a reconstruction against reference cameras: a robust
// Sim(3) fit (Umeyama's closed form, refined in Ceres under a Huber or Cauchy
// loss on camera centres and rotations; docs/eval.md, Pose accuracy) and the
// per-image errors after it. Works on any two models; needs no field.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace carf::eval {

struct CameraPose {
  std::string name;
  Eigen::Matrix3d cam_from_world_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Centre() const { return -cam_from_world_rotation.transpose() * cam_from_world_translation; }
};

enum class RobustLoss { kHuber, kCauchy };

struct PoseAlignmentOptions {
  RobustLoss loss = RobustLoss::kCauchy;  // redescending: gross outliers lose their pull (Huber keeps a constant one)
  double loss_scale = 0.05;  // residuals are unit-free (centres / extent, rotations in radians)
};

struct ImagePoseError {
  std::string name;
  double rotation_deg = 0;   // angle between the aligned and the reference camera rotation
  double position = 0;       // |aligned centre - reference centre|, reference units
  double position_rel = 0;   // position / extent
};

struct PoseAlignment {
  // reference point = scale * rotation * point + translation
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double extent = 0;  // RMS distance of the matched reference centres to their centroid
  size_t reference_images = 0, estimated_images = 0;
  std::vector<ImagePoseError> images;  // matched images, by name
  std::vector<std::string> unregistered;  // reference images the reconstruction lacks
  double median_rotation_deg = 0, median_position = 0, median_position_rel = 0;
  double registered_fraction() const {
    return reference_images ? static_cast<double>(images.size()) / static_cast<double>(reference_images) : 0.0;
  }
};

// Images are matched by name, else by name without extension. InputError
// with fewer than 3 matched images or when their centres are degenerate.
PoseAlignment AlignPoses(const std::vector<CameraPose>& estimated, const std::vector<CameraPose>& reference,
                         const PoseAlignmentOptions& options);

// The poses of a COLMAP model folder (bin or txt).
std::vector<CameraPose> ReadModelPoses(const std::filesystem::path& model_dir);

}  // namespace carf::eval
