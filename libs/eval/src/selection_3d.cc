#include "carf/eval/selection_3d.h"

#include <limits>

#include "carf/core/error.h"

namespace carf::eval {

GaussianOwners LabelGaussians(const splat::GaussianSet& gaussians, const std::vector<synth::SceneShape>& shapes,
                              const PoseAlignment& alignment, double margin) {
  GaussianOwners out;
  out.margin = margin;
  for (const synth::SceneShape& s : shapes) out.objects.push_back(s.id);
  out.counts.assign(shapes.size(), 0);
  out.owner.assign(gaussians.size(), -1);
  out.distance.assign(gaussians.size(), 0.0f);
  for (size_t i = 0; i < gaussians.size(); ++i) {
    const Eigen::Vector3d x(gaussians.means[i * 3], gaussians.means[i * 3 + 1], gaussians.means[i * 3 + 2]);
    const Eigen::Vector3d p = alignment.scale * (alignment.rotation * x) + alignment.translation;
    double best = std::numeric_limits<double>::infinity();
    int which = -1;
    for (size_t k = 0; k < shapes.size(); ++k) {
      const double d = synth::SignedDistance(shapes[k].shape, p);
      if (d < best) {
        best = d;
        which = static_cast<int>(k);
      }
    }
    out.distance[i] = static_cast<float>(best);
    out.owner[i] = best <= margin ? which : -1;
    if (out.owner[i] >= 0) ++out.counts[static_cast<size_t>(which)];
  }
  return out;
}

SelectionScore ScoreSelection(const std::vector<uint32_t>& selected, const GaussianOwners& owners, int object) {
  CARF_ASSERT(object >= 0 && static_cast<size_t>(object) < owners.objects.size());
  SelectionScore s;
  s.selected = selected.size();
  s.object = owners.counts[static_cast<size_t>(object)];
  for (uint32_t i : selected) {
    CARF_ASSERT(i < owners.owner.size());
    if (owners.owner[i] == object) ++s.hits;
  }
  return s;
}

}  // namespace carf::eval
