#include "carf/pairs/model_covisibility.h"

#include <unordered_map>
#include <utility>

#include "carf/core/error.h"

namespace carf::pairs {

namespace {

// Maps COLMAP image ids to view indices: a flat table when ids are dense
// enough (the common case, 12M lookups for a 10k-image model), a hash map
// otherwise.
class ImageIdMap {
 public:
  static constexpr view_t kMissing = ~view_t{0};

  explicit ImageIdMap(const std::map<colmap::image_t, colmap::Image>& images) {
    const colmap::image_t max_id = images.empty() ? 0 : images.rbegin()->first;
    dense_ = static_cast<uint64_t>(max_id) <= 4ull * images.size() + 1024;
    if (dense_) table_.assign(static_cast<size_t>(max_id) + 1, kMissing);
    view_t v = 0;
    for (const auto& [id, image] : images) {
      if (dense_) {
        table_[id] = v++;
      } else {
        sparse_.emplace(id, v++);
      }
    }
  }

  view_t Find(colmap::image_t id) const {
    if (dense_) return id < table_.size() ? table_[id] : kMissing;
    const auto it = sparse_.find(id);
    return it == sparse_.end() ? kMissing : it->second;
  }

 private:
  bool dense_ = true;
  std::vector<view_t> table_;
  std::unordered_map<colmap::image_t, view_t> sparse_;
};

}  // namespace

TrackTable TracksFromReconstruction(const colmap::Reconstruction& rec, std::vector<ViewInfo>* views) {
  views->clear();
  views->reserve(rec.images.size());
  for (const auto& [id, image] : rec.images) views->push_back({id, image.name, 0});

  const ImageIdMap ids(rec.images);
  TrackTable tracks;
  tracks.num_views = static_cast<uint32_t>(rec.images.size());
  size_t num_observations = 0;
  for (const auto& [id, point] : rec.points3D) num_observations += point.track.size();
  tracks.track_offsets.reserve(rec.points3D.size() + 1);
  tracks.track_views.reserve(num_observations);
  for (const auto& [point_id, point] : rec.points3D) {
    for (const colmap::TrackElement& el : point.track) {
      const view_t v = ids.Find(el.image_id);
      if (v == ImageIdMap::kMissing) {
        ThrowInput("3D point {} has an observation in image {}, which is not in the model", point_id,
                   el.image_id);
      }
      tracks.track_views.push_back(v);
    }
    tracks.track_offsets.push_back(tracks.track_views.size());
  }
  return tracks;
}

ModelCovisibility ComputeTrackCovisibility(TrackTable tracks, std::vector<ViewInfo> views) {
  CARF_ASSERT(views.size() == tracks.num_views);
  const CovisibilityIndex index = CovisibilityIndex::Build(std::move(tracks));
  ModelCovisibility result;
  result.stats = index.stats();
  for (view_t v = 0; v < views.size(); ++v) views[v].num_points = index.NumPoints(v);
  result.graph.source = CovisibilitySource::kSparseModel;
  result.graph.views = std::move(views);
  result.graph.pairs = index.CountSharedPoints();
  return result;
}

ModelCovisibility ComputeModelCovisibility(const colmap::Reconstruction& rec) {
  if (rec.images.empty()) ThrowInput("the sparse model has no registered images");
  if (rec.points3D.empty()) {
    ThrowInput("the sparse model has no 3D points (points3D is empty); covisibility needs point tracks");
  }
  std::vector<ViewInfo> views;
  TrackTable tracks = TracksFromReconstruction(rec, &views);
  return ComputeTrackCovisibility(std::move(tracks), std::move(views));
}

}  // namespace carf::pairs
