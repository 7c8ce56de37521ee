// Tile binning. Visible Gaussians are sorted once by camera depth (a stable
// LSD radix sort on the float bits, so ties keep index order as in the
// reference's (tile, depth) radix sort), then scattered in that order into
// per-tile lists with a counting pass: every tile list comes out depth-sorted.
// Lists hold depth ranks (positions in sorted_ids), not Gaussian indices.
// O(N + pairs) and small next to compositing; the list scatter runs on the pool.
#include <algorithm>
#include <cstring>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/gaussian_preprocess.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat::cpu {
namespace {

// Sorts `ids` by `keys` (stable); `tmp_*` are scratch of the same size.
void RadixSortByKey(std::vector<uint32_t>& keys, std::vector<uint32_t>& ids, std::vector<uint32_t>& tmp_keys,
                    std::vector<uint32_t>& tmp_ids) {
  const size_t n = keys.size();
  tmp_keys.resize(n);
  tmp_ids.resize(n);
  for (int shift = 0; shift < 32; shift += 8) {
    size_t count[257] = {0};
    for (size_t i = 0; i < n; ++i) ++count[((keys[i] >> shift) & 0xFF) + 1];
    bool trivial = false;
    for (int b = 0; b < 256; ++b) trivial |= count[b + 1] == n;
    if (trivial) continue;  // every key has the same byte here
    for (int b = 0; b < 256; ++b) count[b + 1] += count[b];
    for (size_t i = 0; i < n; ++i) {
      const size_t dst = count[(keys[i] >> shift) & 0xFF]++;
      tmp_keys[dst] = keys[i];
      tmp_ids[dst] = ids[i];
    }
    keys.swap(tmp_keys);
    ids.swap(tmp_ids);
  }
}

}  // namespace

template <typename T>
void BinGaussiansCpu(RasterContext<T>* ctx) {
  const size_t n = ctx->num_gaussians;
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  ThreadPool& pool = ThreadPool::Global();
  // Tiles of the reference rectangle that meet the pixel footprint, in
  // Gaussian order (sequential memory, parallel); empty when not binned.
  std::vector<int>& bins = ctx->bin_rects;
  bins.resize(n * 4);
  pool.ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t begin, std::ptrdiff_t end, int) {
    for (std::ptrdiff_t id = begin; id < end; ++id) {
      int* b = &bins[id * 4];
      if (ctx->radii[id] <= 0) {
        b[0] = b[1] = b[2] = b[3] = 0;
        continue;
      }
      BinRect(&ctx->rects[id * 4], &ctx->footprints[id * 4], b);
    }
  }, 4096);
  std::vector<uint32_t>& ids = ctx->sorted_ids;
  ids.clear();
  for (size_t i = 0; i < n; ++i)
    if (bins[i * 4 + 2] > bins[i * 4]) ids.push_back(static_cast<uint32_t>(i));
  if constexpr (sizeof(T) == 4) {
    std::vector<uint32_t>& keys = ctx->sort_keys;
    keys.resize(ids.size());
    // Depths are > 0.2, so their IEEE bits order like the values.
    for (size_t k = 0; k < ids.size(); ++k) std::memcpy(&keys[k], &ctx->depths[ids[k]], 4);
    RadixSortByKey(keys, ids, ctx->sort_tmp_keys, ctx->sort_tmp_ids);
  } else {
    std::stable_sort(ids.begin(), ids.end(),
                     [&](uint32_t a, uint32_t b) { return ctx->depths[a] < ctx->depths[b]; });
  }
  // Rank-ordered copies for the scatter (one scattered read per rank, fetched
  // ahead) and the index -> rank map.
  const size_t ranks = ids.size();
  ctx->rank_of.assign(n, UINT32_MAX);
  ctx->rank_rects.resize(ranks * 4);
  pool.ParallelForChunks(0, static_cast<std::ptrdiff_t>(ranks), [&](std::ptrdiff_t begin, std::ptrdiff_t end, int) {
    for (std::ptrdiff_t r = begin; r < end; ++r) {
      if (r + 16 < end) __builtin_prefetch(&bins[ids[r + 16] * 4]);
      const uint32_t id = ids[r];
      std::copy_n(&bins[id * 4], 4, &ctx->rank_rects[r * 4]);
      ctx->rank_of[id] = static_cast<uint32_t>(r);
    }
  }, 4096);
  // Per-tile lists by counting sort, in parallel over P contiguous rank
  // chunks: chunk j's entries of a tile go after those of chunks < j, so each
  // list is in rank order and the result does not depend on P or scheduling.
  std::vector<uint32_t>& ranges = ctx->tile_ranges;
  const int P = static_cast<int>(std::min<size_t>(ThreadPool::Global().num_threads(), std::max<size_t>(1, ranks / 4096)));
  std::vector<uint32_t>& counts = ctx->tile_cursor;  // P x num_tiles, then the write cursors
  counts.assign(static_cast<size_t>(P) * num_tiles, 0);
  auto chunk_begin = [&](int j) { return ranks * static_cast<size_t>(j) / P; };
  ThreadPool::Global().ParallelFor(0, P, [&](std::ptrdiff_t j) {
    uint32_t* cnt = counts.data() + static_cast<size_t>(j) * num_tiles;
    for (size_t rank = chunk_begin(static_cast<int>(j)); rank < chunk_begin(static_cast<int>(j) + 1); ++rank) {
      const int* r = &ctx->rank_rects[rank * 4];
      for (int ty = r[1]; ty < r[3]; ++ty)
        for (int tx = r[0]; tx < r[2]; ++tx) ++cnt[ty * ctx->tiles_x + tx];
    }
  });
  ranges.assign(num_tiles + 1, 0);
  uint32_t total = 0;
  for (int t = 0; t < num_tiles; ++t) {
    ranges[t] = total;
    for (int j = 0; j < P; ++j) {
      uint32_t& c = counts[static_cast<size_t>(j) * num_tiles + t];
      const uint32_t n_here = c;
      c = total;  // chunk j's write cursor in tile t
      total += n_here;
    }
  }
  ranges[num_tiles] = total;
  ctx->tile_lists.resize(total);
  ThreadPool::Global().ParallelFor(0, P, [&](std::ptrdiff_t j) {
    uint32_t* cursor = counts.data() + static_cast<size_t>(j) * num_tiles;
    for (size_t rank = chunk_begin(static_cast<int>(j)); rank < chunk_begin(static_cast<int>(j) + 1); ++rank) {
      const int* r = &ctx->rank_rects[rank * 4];
      for (int ty = r[1]; ty < r[3]; ++ty)
        for (int tx = r[0]; tx < r[2]; ++tx) ctx->tile_lists[cursor[ty * ctx->tiles_x + tx]++] = static_cast<uint32_t>(rank);
    }
  });
}

template void BinGaussiansCpu<float>(RasterContext<float>*);
template void BinGaussiansCpu<double>(RasterContext<double>*);

}  // namespace carf::splat::cpu
