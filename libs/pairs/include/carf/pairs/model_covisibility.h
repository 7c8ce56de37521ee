// Covisibility of a COLMAP sparse model: views are the registered images
// (sorted by image id), P_v are the 3D points whose tracks contain the image.
#pragma once

#include "carf/colmap/reconstruction.h"
#include "carf/pairs/covisibility_graph.h"
#include "carf/pairs/covisibility_index.h"

namespace carf::pairs {

// The model's tracks as a TrackTable whose view v is the v-th image in id
// order; `views` receives the matching ViewInfo (num_points left 0). Throws
// InputError when a track names an image that is not in the model.
TrackTable TracksFromReconstruction(const colmap::Reconstruction& rec, std::vector<ViewInfo>* views);

struct ModelCovisibility {
  CovisibilityGraph graph;  // source = kSparseModel, views[v].num_points = |P_v|
  CovisibilityIndexStats stats;
};

// Builds the index over the model's tracks and counts shared points.
// Throws InputError when the model has no images or no 3D points.
ModelCovisibility ComputeModelCovisibility(const colmap::Reconstruction& rec);

// The same from a prepared TrackTable and view list (used by the above and
// by the benchmark).
ModelCovisibility ComputeTrackCovisibility(TrackTable tracks, std::vector<ViewInfo> views);

}  // namespace carf::pairs
