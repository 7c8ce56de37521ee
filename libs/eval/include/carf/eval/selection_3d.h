// 3D scores of a query's selected Gaussians (docs/eval.md, 3D selection):
// where the ground truth has geometry (a carf_synth scene.json), every
// Gaussian of the workspace is given the object whose solid contains its
// centre (within a margin, after the Sim(3) that maps the reconstruction's
// cameras onto the true ones), and a selection is scored by counts:
// precision = kept ∩ object / kept, recall = kept ∩ object / object.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "carf/eval/pose_alignment.h"
#include "carf/splat/gaussians.h"
#include "carf/synthscene/scene_geometry.h"

namespace carf::eval {

struct GaussianOwners {
  std::vector<std::string> objects;  // scene.json's ids
  std::vector<int> owner;            // per Gaussian: index into objects, -1 for none (table, room, floaters)
  std::vector<float> distance;       // per Gaussian: signed distance to the nearest object's solid (truth units)
  std::vector<size_t> counts;        // Gaussians per object
  double margin = 0;                 // truth units
};

// Each centre mapped into the truth frame by `alignment` (reference =
// scale R x + t) goes to the object of least signed distance when that is
// <= margin (objects rest apart, so ties are at most a margin wide).
GaussianOwners LabelGaussians(const splat::GaussianSet& gaussians, const std::vector<synth::SceneShape>& shapes,
                              const PoseAlignment& alignment, double margin);

struct SelectionScore {
  size_t selected = 0, object = 0, hits = 0;
  double precision() const { return selected ? static_cast<double>(hits) / static_cast<double>(selected) : 0.0; }
  double recall() const { return object ? static_cast<double>(hits) / static_cast<double>(object) : 0.0; }
  double iou() const {
    const size_t u = selected + object - hits;
    return u ? static_cast<double>(hits) / static_cast<double>(u) : 0.0;
  }
};

// `selected`: Gaussian indices; `object`: an index into owners.objects.
SelectionScore ScoreSelection(const std::vector<uint32_t>& selected, const GaussianOwners& owners, int object);

}  // namespace carf::eval
