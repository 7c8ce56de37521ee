// CovisibilityIndex: an inverted index over point tracks that yields the
// shared-point count of every image pair that shares a point, without ever
// looping over all image pairs.
//
// Input is a TrackTable: for every 3D point, the views that observe it (its
// track), in compressed rows. Build() dedupes each track (COLMAP allows one
// image to observe a point twice, through two 2D points; it counts once) and
// builds the inverse (view -> sorted point indices). Points are renumbered
// by their first view so that the counting pass reads memory nearly in order.
//
// CountSharedPoints() then visits, for every view a, each point p in P_a and
// each view b > a in track(p), incrementing a per-worker dense counter for b.
// Work is  sum_p |track(p)|^2 / 2  increments (tracks are short), memory is
// O(observations) plus one counter array of num_views per worker.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "carf/pairs/covisibility_graph.h"

namespace carf::pairs {

// Point index: dense position of a point in a TrackTable (not a COLMAP id).
using point_t = uint32_t;

// Tracks in compressed rows: the track of point p is
// track_views[track_offsets[p] .. track_offsets[p + 1]).
struct TrackTable {
  uint32_t num_views = 0;
  std::vector<uint64_t> track_offsets = {0};  // num_points() + 1 entries, non-decreasing
  std::vector<view_t> track_views;            // every entry < num_views

  size_t num_points() const { return track_offsets.size() - 1; }
  size_t num_observations() const { return track_views.size(); }

  // Appends one track (duplicates allowed; Build() removes them).
  void AddTrack(const view_t* views, size_t count) {
    track_views.insert(track_views.end(), views, views + count);
    track_offsets.push_back(track_views.size());
  }
  void AddTrack(const std::vector<view_t>& views) { AddTrack(views.data(), views.size()); }
};

// A read-only view of a contiguous run of ids.
template <typename T>
struct IdSpan {
  const T* data = nullptr;
  size_t size = 0;
  const T* begin() const { return data; }
  const T* end() const { return data + size; }
  T operator[](size_t i) const { return data[i]; }
};

struct CovisibilityIndexStats {
  size_t num_points = 0;
  size_t num_observations = 0;       // after dedup
  size_t duplicate_observations = 0; // same view twice in one track (removed)
  size_t empty_tracks = 0;           // points observed by no view
  size_t single_view_tracks = 0;     // points observed by one view only (share nothing)
};

class CovisibilityIndex {
 public:
  // Takes the tracks by value (move them in to avoid a copy). Throws
  // InputError when a track names a view >= num_views or offsets are broken,
  // or when there are 2^32 points or more.
  static CovisibilityIndex Build(TrackTable tracks);

  uint32_t num_views() const { return num_views_; }
  size_t num_points() const { return track_offsets_.size() - 1; }
  const CovisibilityIndexStats& stats() const { return stats_; }

  // |P_v|: distinct points observed by view v.
  uint32_t NumPoints(view_t v) const {
    return static_cast<uint32_t>(view_offsets_[v + 1] - view_offsets_[v]);
  }
  // Points are stored renumbered by their first view (for memory locality);
  // PointsOf/ViewsOf use these internal indices, InputPoint maps one back
  // to its index in the TrackTable given to Build().
  point_t InputPoint(point_t internal) const { return input_point_[internal]; }

  // P_v as sorted internal point indices.
  IdSpan<point_t> PointsOf(view_t v) const {
    return {view_points_.data() + view_offsets_[v], NumPoints(v)};
  }
  // track(p) of internal point p as sorted, unique view indices.
  IdSpan<view_t> ViewsOf(point_t p) const {
    return {track_views_.data() + track_offsets_[p],
            static_cast<size_t>(track_offsets_[p + 1] - track_offsets_[p])};
  }

  // Every pair with at least one shared point, sorted by (view_a, view_b).
  // Parallel over views on ThreadPool::Global(); the result does not depend
  // on the number of threads.
  std::vector<PairCount> CountSharedPoints() const;

  // |P_a ∩ P_b| of one pair by merging the two sorted point lists
  // (O(|P_a| + |P_b|); for lookups and as the reference in tests).
  uint32_t SharedPoints(view_t a, view_t b) const;

 private:
  CovisibilityIndex() = default;

  uint32_t num_views_ = 0;
  std::vector<uint64_t> track_offsets_;  // point -> views (deduped, sorted)
  std::vector<view_t> track_views_;
  std::vector<uint64_t> view_offsets_;   // view -> points (sorted)
  std::vector<point_t> view_points_;
  std::vector<point_t> input_point_;     // internal point -> TrackTable index
  CovisibilityIndexStats stats_;
};

}  // namespace carf::pairs
