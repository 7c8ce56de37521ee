#include "carf/pairs/covisibility_index.h"

#include <algorithm>
#include <atomic>
#include <limits>
#include <utility>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::pairs {

namespace {

// Views per work block of CountSharedPoints: small enough to balance load
// over workers, large enough that the per-block output vectors stay few.
constexpr size_t kViewsPerBlock = 64;

// Tracks per work block when deduplicating.
constexpr size_t kTracksPerBlock = 1 << 14;

}  // namespace

CovisibilityIndex CovisibilityIndex::Build(TrackTable tracks) {
  const size_t num_points = tracks.num_points();
  if (tracks.track_offsets.empty() || tracks.track_offsets.front() != 0 ||
      tracks.track_offsets.back() != tracks.track_views.size()) {
    ThrowInput("track table: offsets do not cover the {} observations", tracks.track_views.size());
  }
  if (num_points >= std::numeric_limits<point_t>::max()) {
    ThrowInput("track table: {} points exceed the index limit of {}", num_points,
               std::numeric_limits<point_t>::max() - 1);
  }
  for (size_t p = 0; p < num_points; ++p) {
    if (tracks.track_offsets[p] > tracks.track_offsets[p + 1]) {
      ThrowInput("track table: offsets decrease at point {}", p);
    }
  }

  // Pass 1 (parallel over blocks of tracks): sort and dedupe each track in
  // place, remembering its new length. Tracks are disjoint ranges, so blocks
  // never touch the same memory.
  const size_t num_views = tracks.num_views;
  std::vector<uint32_t> new_length(num_points, 0);
  std::atomic<bool> bad_view{false};
  const size_t num_track_blocks = (num_points + kTracksPerBlock - 1) / kTracksPerBlock;
  ThreadPool::Global().ParallelFor(0, static_cast<std::ptrdiff_t>(num_track_blocks), [&](std::ptrdiff_t block) {
    const size_t begin = static_cast<size_t>(block) * kTracksPerBlock;
    const size_t end = std::min(num_points, begin + kTracksPerBlock);
    for (size_t p = begin; p < end; ++p) {
      view_t* first = tracks.track_views.data() + tracks.track_offsets[p];
      view_t* last = tracks.track_views.data() + tracks.track_offsets[p + 1];
      std::sort(first, last);
      if (first != last && *(last - 1) >= num_views) bad_view.store(true, std::memory_order_relaxed);
      new_length[p] = static_cast<uint32_t>(std::unique(first, last) - first);
    }
  });
  if (bad_view.load()) {
    ThrowInput("track table: a track names a view outside [0, {})", num_views);
  }

  CovisibilityIndex index;
  index.num_views_ = static_cast<uint32_t>(num_views);
  CovisibilityIndexStats& stats = index.stats_;
  stats.num_points = num_points;

  // Pass 2 (sequential): count deduped observations per track and per
  // first view. Points are then renumbered in order of their first view
  // (stable, so ties keep input order): CountSharedPoints walks views in
  // order and touches the tracks of each view's points, which after this
  // renumbering lie close together in memory instead of all over the table.
  // Empty tracks go last.
  std::vector<uint64_t> first_view_start(num_views + 2, 0);
  uint64_t num_kept = 0;
  for (size_t p = 0; p < num_points; ++p) {
    const uint64_t read = tracks.track_offsets[p];
    const uint32_t len = new_length[p];
    stats.duplicate_observations += (tracks.track_offsets[p + 1] - read) - len;
    if (len == 0) ++stats.empty_tracks;
    if (len == 1) ++stats.single_view_tracks;
    const size_t first = len == 0 ? num_views : tracks.track_views[read];
    ++first_view_start[first + 1];
    num_kept += len;
  }
  stats.num_observations = num_kept;
  for (size_t v = 0; v <= num_views; ++v) first_view_start[v + 1] += first_view_start[v];

  // Internal order: input_point_[q] = input index of internal point q.
  index.input_point_.resize(num_points);
  for (size_t p = 0; p < num_points; ++p) {
    const size_t first = new_length[p] == 0 ? num_views : tracks.track_views[tracks.track_offsets[p]];
    index.input_point_[first_view_start[first]++] = static_cast<point_t>(p);
  }
  first_view_start = {};

  // Gather tracks in internal order, counting points per view.
  index.track_offsets_.resize(num_points + 1);
  index.track_views_.resize(num_kept);
  std::vector<uint64_t> view_offsets(num_views + 1, 0);
  uint64_t write = 0;
  for (size_t q = 0; q < num_points; ++q) {
    const point_t p = index.input_point_[q];
    const view_t* src = tracks.track_views.data() + tracks.track_offsets[p];
    index.track_offsets_[q] = write;
    for (uint32_t k = 0; k < new_length[p]; ++k) {
      index.track_views_[write++] = src[k];
      ++view_offsets[src[k] + 1];
    }
  }
  index.track_offsets_[num_points] = write;
  tracks = {};
  new_length = {};

  // Inverse (counting sort by view): filling in increasing internal point
  // order keeps every view's point list sorted.
  for (size_t v = 0; v < num_views; ++v) view_offsets[v + 1] += view_offsets[v];
  index.view_points_.resize(write);
  std::vector<uint64_t> cursor(view_offsets.begin(), view_offsets.end() - 1);
  for (size_t q = 0; q < num_points; ++q) {
    for (uint64_t k = index.track_offsets_[q]; k < index.track_offsets_[q + 1]; ++k) {
      index.view_points_[cursor[index.track_views_[k]]++] = static_cast<point_t>(q);
    }
  }
  index.view_offsets_ = std::move(view_offsets);
  return index;
}

std::vector<PairCount> CovisibilityIndex::CountSharedPoints() const {
  // Work mapping: views are cut into blocks of kViewsPerBlock; each pool
  // worker pulls blocks from an atomic counter (dynamic scheduling, because
  // views differ a lot in point count). For a view a the worker walks every
  // point p of P_a and every view b > a in track(p) (tracks are sorted, so
  // these are a suffix), counting in its own dense array counts[b] and
  // recording first touches. After a, the touched views are sorted, emitted
  // as (a, b, counts[b]) and their counters reset, so the array stays zero
  // between views and is never cleared in full.
  // Memory: one uint32 array of num_views per worker slot; outputs go to one
  // vector per block and are concatenated in block order, which makes the
  // result independent of scheduling. Hazards: none shared but the block
  // counter; each slot's scratch is used by one running chunk at a time.
  ThreadPool& pool = ThreadPool::Global();
  const size_t n = num_views_;
  const size_t num_blocks = (n + kViewsPerBlock - 1) / kViewsPerBlock;
  std::vector<std::vector<PairCount>> block_pairs(num_blocks);
  const int num_slots = pool.num_threads();
  std::vector<std::vector<uint32_t>> slot_counts(num_slots);
  std::atomic<size_t> next_block{0};

  pool.ParallelForChunks(
      0, num_slots,
      [&](std::ptrdiff_t, std::ptrdiff_t, int slot) {
        std::vector<uint32_t>& counts = slot_counts[slot];
        if (counts.size() != n) counts.assign(n, 0);
        std::vector<view_t> touched;
        for (size_t block = next_block.fetch_add(1); block < num_blocks; block = next_block.fetch_add(1)) {
          std::vector<PairCount>& out = block_pairs[block];
          const size_t end = std::min(n, (block + 1) * kViewsPerBlock);
          for (size_t a = block * kViewsPerBlock; a < end; ++a) {
            touched.clear();
            const view_t va = static_cast<view_t>(a);
            for (const point_t p : PointsOf(va)) {
              const IdSpan<view_t> track = ViewsOf(p);
              const view_t* it = std::upper_bound(track.begin(), track.end(), va);
              for (; it != track.end(); ++it) {
                if (counts[*it]++ == 0) touched.push_back(*it);
              }
            }
            std::sort(touched.begin(), touched.end());
            for (const view_t b : touched) {
              out.push_back({va, b, counts[b]});
              counts[b] = 0;
            }
          }
        }
      },
      1);

  size_t total = 0;
  for (const auto& block : block_pairs) total += block.size();
  std::vector<PairCount> pairs;
  pairs.reserve(total);
  for (auto& block : block_pairs) {
    pairs.insert(pairs.end(), block.begin(), block.end());
    block = {};
  }
  return pairs;
}

uint32_t CovisibilityIndex::SharedPoints(view_t a, view_t b) const {
  CARF_ASSERT(a < num_views_ && b < num_views_);
  const IdSpan<point_t> pa = PointsOf(a);
  const IdSpan<point_t> pb = PointsOf(b);
  uint32_t shared = 0;
  const point_t* i = pa.begin();
  const point_t* j = pb.begin();
  while (i != pa.end() && j != pb.end()) {
    if (*i < *j) {
      ++i;
    } else if (*j < *i) {
      ++j;
    } else {
      ++shared, ++i, ++j;
    }
  }
  return shared;
}

}  // namespace carf::pairs
