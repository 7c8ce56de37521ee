// Frozen geometry: the forward-order replay, the channel-only backward and
// the weight capture. Internal, a part of tile_kernels.h: include that, not
// this.
#pragma once

#include "cpu/tile_common.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

// Forward-order replay of a tile's contributions (fixed geometry): for each
// Gaussian of the list up to the tile's last contributor and each segment the
// forward composited, the weights w = alpha T of exactly the pixels it
// contributed to (the forward's own arithmetic, so the same values), zero in
// the other lanes. A pixel contributes at list position k when k is before its
// last contributor and alpha >= 1/255 (the forward stops a pixel only after
// its last contributor). `visit` is called as
//   visit.Begin(k, rank), visit.Segment(p0, weight, contrib) per segment,
//   visit.End(k, rank)
// with the tile-local first pixel p0 of the segment. Used by the
// channel-only backward and by the capture of the compositing weights.
template <typename T>
struct ReplayScratch {
  alignas(64) T px[kTilePixels];
  alignas(64) T py[kTilePixels];
  alignas(64) T trans[kTilePixels];
  alignas(64) typename Simd8<T>::Int last[kTilePixels];
  uint32_t seg_last[kSegments];
};

template <typename T, typename Visitor>
inline void ReplayTile(int tile, const RasterContext<T>* ctx, Visitor& visit) {
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  thread_local ReplayScratch<T> s;
  const int x0 = (tile % ctx->tiles_x) * kTileSize, y0 = (tile / ctx->tiles_x) * kTileSize;
  const uint32_t max_last = LoadTilePixels(ctx, x0, y0, s.px, s.py, s.last, s.seg_last);
  std::fill(s.trans, s.trans + kTilePixels, T(1));
  const uint32_t begin = ctx->tile_ranges[tile];
  const V max_alpha = Splat8<V>(T(kMaxAlpha)), zero = Splat8<V>(T(0)), one = Splat8<V>(T(1));
  SegmentArg<T> arg;
  // Segments with a contributor at or after k: they close in increasing
  // order of seg_last as k walks up.
  int order[kSegments];
  uint32_t open = 0;
  for (int seg = 0; seg < kSegments; ++seg) open |= s.seg_last[seg] > 0 ? SegmentBit(seg) : 0;
  SegmentsByLast(s.seg_last, /*decreasing=*/false, order);
  int closed = 0;
  for (uint32_t k = 0; k < max_last; ++k) {
    while (closed < kSegments && s.seg_last[order[closed]] <= k) open &= ~SegmentBit(order[closed++]);
    const uint32_t todo = ctx->tile_masks[begin + k] & open;
    if (todo == 0) continue;
    const uint32_t g = ctx->tile_lists[begin + k];
    if (k + kPrefetchAhead < max_last)
      __builtin_prefetch(ctx->packed.data() + static_cast<size_t>(ctx->tile_lists[begin + k + kPrefetchAhead]) * kPackStride);
    const TileRecord<T> R = TileRecord<T>::Load(ctx->packed.data() + static_cast<size_t>(g) * kPackStride);
    arg.Init(R, s.px, y0, ctx->tile_masks[begin + k], ctx->kernel_flags);
    const M vk = Splat8<M>(static_cast<typename Simd8<T>::Int>(k));
    visit.Begin(k, g);
    arg.ForEach(todo, [&](int seg, const V& raw_alpha, const M& ok) {
      const int p0 = seg * kSegment;
      const V alpha = Min8(raw_alpha, max_alpha);
      const M contrib = (vk < Load8<M>(s.last + p0)) & ok;
      const V trans = Load8<V>(s.trans + p0);
      visit.Segment(p0, Select8(contrib, alpha * trans, zero), contrib);
      Store8(s.trans + p0, Select8(contrib, trans * (one - alpha), trans));
    });
    visit.End(k, g);
  }
}

// Channel-only backward of one tile (frozen geometry): per Gaussian, the sum
// over its pixels of w dL/dpix_c, into slot[rank * C + c].
template <typename T, int kC>
void BackwardChannelsTile(int tile, int runtime_c, const RasterOutputGrads<T>& og, const RasterContext<T>* ctx,
                          T* slot) {
  using V = typename Simd8<T>::V;
  const int C = kC > 0 ? kC : runtime_c;
  alignas(64) thread_local T dpix[kMaxChannels][kTilePixels];
  const int W = ctx->width, H = ctx->height;
  const size_t plane = static_cast<size_t>(W) * H;
  const int x0 = (tile % ctx->tiles_x) * kTileSize, y0 = (tile / ctx->tiles_x) * kTileSize;
  for (int p = 0; p < kTilePixels; ++p) {
    const int x = x0 + (p % kTileSize), y = y0 + (p / kTileSize);
    const bool inside = x < W && y < H;
    const size_t pix = inside ? static_cast<size_t>(y) * W + x : 0;
    for (int c = 0; c < C; ++c) dpix[c][p] = inside ? og.image[c * plane + pix] : T(0);
  }
  struct Visitor {
    int C;
    T* slot;
    V lanes[kC > 0 ? kC : kMaxChannels];
    void Begin(uint32_t, uint32_t) {
      for (int c = 0; c < C; ++c) lanes[c] = Splat8<V>(T(0));
    }
    void Segment(int p0, const V& w, const typename Simd8<T>::M&) {
      for (int c = 0; c < C; ++c) lanes[c] += w * Load8<V>(dpix[c] + p0);
    }
    void End(uint32_t, uint32_t g) {
      T* rec = slot + static_cast<size_t>(g) * C;
      for (int c = 0; c < C; ++c) rec[c] += LaneSum8(lanes[c]);
    }
  } visit{C, slot, {}};
  ReplayTile(tile, ctx, visit);
}

// Weight capture of one tile: pass 0 counts each pixel's contributions into
// counts[pix]; pass 1 writes them, in depth order, at cursor[pix] onwards
// (advancing the cursor): ids are Gaussian indices.
template <typename T>
void CaptureWeightsTile(int tile, int pass, const RasterContext<T>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                        float* weights) {
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  const int W = ctx->width;
  const int x0 = (tile % ctx->tiles_x) * kTileSize, y0 = (tile / ctx->tiles_x) * kTileSize;
  struct Visitor {
    int pass, W, x0, y0;
    const RasterContext<T>* ctx;
    uint64_t* cur;
    uint32_t* ids;
    float* weights;
    uint32_t id = 0;
    void Begin(uint32_t, uint32_t rank) { id = ctx->sorted_ids[rank]; }
    void Segment(int p0, const V& w, const M& contrib) {
      for (int l = 0; l < kSegment; ++l) {
        if (contrib[l] == 0) continue;
        const int p = p0 + l;
        const size_t pix = static_cast<size_t>(y0 + p / kTileSize) * W + (x0 + p % kTileSize);
        if (pass == 0) {
          ++cur[pix];
        } else {
          const uint64_t at = cur[pix]++;
          ids[at] = id;
          weights[at] = static_cast<float>(w[l]);
        }
      }
    }
    void End(uint32_t, uint32_t) {}
  } visit{pass, W, x0, y0, ctx, counts_or_cursor, ids, weights};
  ReplayTile(tile, ctx, visit);
}

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
