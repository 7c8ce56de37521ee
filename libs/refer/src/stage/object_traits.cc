#include "carf/refer/object_traits.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>

#include <Eigen/Geometry>

#include "carf/splat/math/sh.h"
#include "carf/text/colour_terms.h"

namespace carf::refer {

namespace {

double Percentile(std::vector<double> v, double q) {
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// Area of the convex hull of 2D points (Andrew's monotone chain).
double HullArea(std::vector<Eigen::Vector2d> p) {
  if (p.size() < 3) return 0;
  std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  std::vector<Eigen::Vector2d> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  double area = 0;
  for (size_t i = 0; i + 1 < k; ++i) area += h[i].x() * h[i + 1].y() - h[i + 1].x() * h[i].y();
  return std::abs(area) / 2;
}

// The level of what the object stands on: the median height of the Gaussians
// in a ring around its footprint (1.5 to 3 times its radius) that are not its
// own and lie no higher than its top nor further below its bottom than its
// own height; none with fewer than kMinGround of them.
constexpr size_t kMinGround = 16;
std::optional<double> GroundAround(const splat::GaussianSet& g, const std::vector<uint32_t>& selection,
                                   const SceneFrame& frame, const Eigen::Vector2d& footprint, double radius,
                                   double bottom, double top) {
  std::vector<char> own(g.size(), 0);
  for (uint32_t i : selection) own[i] = 1;
  std::vector<double> levels;
  for (size_t i = 0; i < g.size(); ++i) {
    if (own[i]) continue;
    const Eigen::Vector3d x(g.means[3 * i], g.means[3 * i + 1], g.means[3 * i + 2]);
    const double u = x.dot(frame.up);
    if (u > top || u < bottom - (top - bottom)) continue;
    const double d = (Eigen::Vector2d(x.dot(frame.ground_x), x.dot(frame.ground_y)) - footprint).norm();
    if (d >= 1.5 * radius && d <= 3 * radius) levels.push_back(u);
  }
  if (levels.size() < kMinGround) return std::nullopt;
  return Percentile(levels, 0.5);
}

}  // namespace

SceneFrame SceneFrameOf(const std::vector<splat::RasterCamera>& cameras) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const splat::RasterCamera& c : cameras) {
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(c.cam_from_world_rotation.data());
    up += -r.row(1).transpose();  // the image's -y (up on screen) in world coordinates
  }
  SceneFrame f;
  if (up.norm() < 1e-9 * std::max<size_t>(cameras.size(), 1)) return f;
  f.up = up.normalized();
  const Eigen::Vector3d any = std::abs(f.up.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  f.ground_x = f.up.cross(any).normalized();
  f.ground_y = f.up.cross(f.ground_x);
  return f;
}

text::ObjectTraits ObjectTraitsOf(const splat::GaussianSet& gaussians, const std::vector<uint32_t>& selection,
                                  const SceneFrame& frame) {
  text::ObjectTraits t;
  if (selection.size() < 4) return t;
  std::vector<double> u, gx, gy;
  std::map<std::string, double> colour;
  double total = 0;
  const int k = gaussians.num_sh_coeffs();
  for (uint32_t i : selection) {
    const Eigen::Vector3d x(gaussians.means[3 * i], gaussians.means[3 * i + 1], gaussians.means[3 * i + 2]);
    u.push_back(x.dot(frame.up));
    gx.push_back(x.dot(frame.ground_x));
    gy.push_back(x.dot(frame.ground_y));
    const float* dc = &gaussians.sh[static_cast<size_t>(i) * static_cast<size_t>(k) * 3];
    const auto c0 = static_cast<float>(splat::sh_constants::kC0);
    const double w = 1.0 / (1.0 + std::exp(-static_cast<double>(gaussians.logit_opacities[i])));
    colour[text::ColourTermOf(0.5f + c0 * dc[0], 0.5f + c0 * dc[1], 0.5f + c0 * dc[2])] += w;
    total += w;
  }
  t.known = true;
  t.footprint = {Percentile(gx, 0.5), Percentile(gy, 0.5)};
  // A stray Gaussian far from the object would widen a hull: those farther from
  // the footprint than twice the 90th percentile of the distances are left out.
  std::vector<double> r(u.size());
  for (size_t j = 0; j < u.size(); ++j) r[j] = (Eigen::Vector2d(gx[j], gy[j]) - t.footprint).norm();
  const double radius = Percentile(r, 0.9), reach = 2 * radius;
  const double top = Percentile(u, 0.95);
  double bottom = Percentile(u, 0.05);
  const std::optional<double> ground = GroundAround(gaussians, selection, frame, t.footprint, radius, bottom, top);
  if (ground && *ground < top) bottom = std::min(bottom, *ground);
  t.height = top - bottom;
  std::vector<std::vector<Eigen::Vector2d>> slices(kVolumeSlices);
  for (size_t j = 0; j < u.size(); ++j) {
    if (u[j] < bottom || u[j] > top || !(top > bottom) || r[j] > reach) continue;
    const int s = std::min(kVolumeSlices - 1, static_cast<int>((u[j] - bottom) / (top - bottom) * kVolumeSlices));
    slices[static_cast<size_t>(s)].emplace_back(gx[j], gy[j]);
  }
  // The underside of an object on a table is seen little: the slices below the
  // lowest one holding a quarter of the mean count are taken as wide as it.
  size_t kept = 0;
  for (const auto& s : slices) kept += s.size();
  size_t first = 0;
  while (first + 1 < slices.size() && 4 * kVolumeSlices * slices[first].size() < kept) ++first;
  const double first_area = HullArea(slices[first]);
  for (size_t k = 0; k < slices.size(); ++k) {
    t.volume += (k < first ? first_area : HullArea(slices[k])) * t.height / kVolumeSlices;
  }
  for (const auto& [name, w] : colour) t.colours.emplace_back(name, total > 0 ? w / total : 0.0);
  std::stable_sort(t.colours.begin(), t.colours.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  return t;
}

}  // namespace carf::refer
