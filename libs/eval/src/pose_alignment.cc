#include "carf/eval/pose_alignment.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include <Eigen/Geometry>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "carf/colmap/reconstruction_io.h"
#include "carf/core/error.h"
#include "carf/masks/workspace_images.h"

namespace carf::eval {

namespace {

struct Match {
  const CameraPose* estimated;
  const CameraPose* reference;
};

std::vector<Match> MatchByName(const std::vector<CameraPose>& estimated, const std::vector<CameraPose>& reference) {
  std::map<std::string, const CameraPose*> by_name, by_stem;
  for (const CameraPose& p : estimated) {
    by_name[p.name] = &p;
    by_stem[masks::ImageStem(p.name)] = &p;
  }
  std::vector<Match> out;
  for (const CameraPose& r : reference) {
    const CameraPose* e = nullptr;
    if (const auto it = by_name.find(r.name); it != by_name.end()) e = it->second;
    else if (const auto st = by_stem.find(masks::ImageStem(r.name)); st != by_stem.end()) e = st->second;
    if (e) out.push_back({e, &r});
  }
  return out;
}

// (s R c + t - c_ref) / extent, with R as angle-axis and s = exp(log_s).
struct CentreResidual {
  Eigen::Vector3d c, c_ref;
  double inv_extent;
  template <typename T>
  bool operator()(const T* aa, const T* t, const T* log_s, T* r) const {
    const T p[3] = {T(c.x()), T(c.y()), T(c.z())};
    T rp[3];
    ceres::AngleAxisRotatePoint(aa, p, rp);
    const T s = exp(log_s[0]);
    for (int k = 0; k < 3; ++k) r[k] = (s * rp[k] + t[k] - T(c_ref[k])) * T(inv_extent);
    return true;
  }
};

// AngleAxis(R_ref^T · R_cam · R^T): the aligned camera rotation R_cam R^T against the reference.
struct RotationResidual {
  Eigen::Matrix3d r_cam, r_ref;
  template <typename T>
  bool operator()(const T* aa, T* r) const {
    Eigen::Matrix<T, 3, 3> R;
    ceres::AngleAxisToRotationMatrix(aa, ceres::ColumnMajorAdapter3x3(R.data()));
    const Eigen::Matrix<T, 3, 3> e = r_ref.transpose().cast<T>() * r_cam.cast<T>() * R.transpose();
    ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(e.data()), r);
    return true;
  }
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
}

ceres::LossFunction* MakeLoss(const PoseAlignmentOptions& o) {
  if (o.loss == RobustLoss::kCauchy) return new ceres::CauchyLoss(o.loss_scale);
  return new ceres::HuberLoss(o.loss_scale);
}

}  // namespace

PoseAlignment AlignPoses(const std::vector<CameraPose>& estimated, const std::vector<CameraPose>& reference,
                         const PoseAlignmentOptions& options) {
  const std::vector<Match> matches = MatchByName(estimated, reference);
  if (matches.size() < 3) {
    ThrowInput("only {} of the {} reference images are in the reconstruction; a similarity needs 3", matches.size(),
               reference.size());
  }
  const int n = static_cast<int>(matches.size());
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (int i = 0; i < n; ++i) {
    src.col(i) = matches[i].estimated->Centre();
    dst.col(i) = matches[i].reference->Centre();
  }
  const Eigen::Vector3d centroid = dst.rowwise().mean();
  const double extent = std::sqrt((dst.colwise() - centroid).squaredNorm() / n);
  const double src_extent = std::sqrt((src.colwise() - src.rowwise().mean()).squaredNorm() / n);
  if (!(extent > 0) || !(src_extent > 0)) ThrowInput("the matched camera centres all coincide; no similarity is defined");

  // Closed form first (least squares on the centres), then the robust refinement.
  const Eigen::Matrix4d init = Eigen::umeyama(src, dst, true);
  const double s0 = init.block<3, 3>(0, 0).col(0).norm();
  const Eigen::Matrix3d r0 = init.block<3, 3>(0, 0) / s0;
  double aa[3], t[3] = {init(0, 3), init(1, 3), init(2, 3)}, log_s = std::log(s0);
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(r0.data()), aa);

  ceres::Problem problem;
  for (const Match& m : matches) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CentreResidual, 3, 3, 3, 1>(
                                 new CentreResidual{m.estimated->Centre(), m.reference->Centre(), 1.0 / extent}),
                             MakeLoss(options), aa, t, &log_s);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RotationResidual, 3, 3>(new RotationResidual{
                                 m.estimated->cam_from_world_rotation, m.reference->cam_from_world_rotation}),
                             MakeLoss(options), aa);
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 100;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);

  PoseAlignment out;
  out.scale = std::exp(log_s);
  ceres::AngleAxisToRotationMatrix(aa, ceres::ColumnMajorAdapter3x3(out.rotation.data()));
  out.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  out.extent = extent;
  out.reference_images = reference.size();
  out.estimated_images = estimated.size();
  std::vector<double> rot, pos, rel;
  for (const Match& m : matches) {
    ImagePoseError e;
    e.name = m.reference->name;
    const Eigen::Vector3d c = out.scale * out.rotation * m.estimated->Centre() + out.translation;
    e.position = (c - m.reference->Centre()).norm();
    e.position_rel = e.position / extent;
    const Eigen::Matrix3d d =
        m.reference->cam_from_world_rotation.transpose() * m.estimated->cam_from_world_rotation * out.rotation.transpose();
    e.rotation_deg = Eigen::AngleAxisd(d).angle() * 180.0 / M_PI;
    rot.push_back(e.rotation_deg);
    pos.push_back(e.position);
    rel.push_back(e.position_rel);
    out.images.push_back(e);
  }
  for (const CameraPose& r : reference) {
    if (std::none_of(matches.begin(), matches.end(), [&](const Match& m) { return m.reference == &r; })) {
      out.unregistered.push_back(r.name);
    }
  }
  out.median_rotation_deg = Median(rot);
  out.median_position = Median(pos);
  out.median_position_rel = Median(rel);
  return out;
}

std::vector<CameraPose> ReadModelPoses(const std::filesystem::path& model_dir) {
  if (!colmap::IsModelDirectory(model_dir)) {
    ThrowInput("{}: not a COLMAP model folder (cameras, images and points3D as .bin or .txt)", model_dir.string());
  }
  const colmap::Reconstruction model = colmap::ReadReconstruction(model_dir);
  std::vector<CameraPose> out;
  for (const auto& [id, image] : model.images) {
    CameraPose p;
    p.name = image.name;
    p.cam_from_world_rotation = image.cam_from_world_rotation.normalized().toRotationMatrix();
    p.cam_from_world_translation = image.cam_from_world_translation;
    out.push_back(p);
  }
  std::sort(out.begin(), out.end(), [](const CameraPose& a, const CameraPose& b) { return a.name < b.name; });
  return out;
}

}  // namespace carf::eval
