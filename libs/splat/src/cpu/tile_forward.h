// The forward tile kernel: compositing front to back. Internal, a part of
// tile_kernels.h: include that, not this.
#pragma once

#include "cpu/tile_common.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

template <typename T>
struct ForwardScratch {
  using Int = typename Simd8<T>::Int;
  alignas(64) T px[kTilePixels];
  alignas(64) T trans[kTilePixels];
  alignas(64) Int active[kTilePixels];      // lane masks: -1 while the pixel composites
  alignas(64) Int last[kTilePixels];        // 1-based list position of the last contributor
  alignas(64) T alpha[kTilePixels];  // the current Gaussian's alpha, 0 where it may not composite (first pass)
  alignas(64) T weight_alpha[kTilePixels];  // alpha where this Gaussian contributes, else 0
  alignas(64) T trans_before[kTilePixels];
  alignas(64) T acc_depth[kTilePixels];
  alignas(64) T acc[kMaxChannels][kTilePixels];
  alignas(64) uint32_t last_u[kTilePixels];  // last, for the copy out
  int touched[kSegments];
};

// acc += value * (w * t) over one segment (restrict: the arrays never overlap).
template <typename T>
inline void AccumulateSegment(T* __restrict acc, const T* __restrict w, const T* __restrict t, T value) {
  for (int l = 0; l < kSegment; ++l) acc[l] += value * (w[l] * t[l]);
}

// kDepth: accumulate the depth output (RasterOptions::render_depth).
template <typename T, int kC, bool kDepth>
void ForwardTile(int tile, int runtime_c, const T* colors, const T* background, RasterContext<T>* ctx,
                 RasterOutput<T>* out) {
  const int C = kC > 0 ? kC : runtime_c;
  thread_local ForwardScratch<T> s;
  const int W = ctx->width, H = ctx->height;
  const int x0 = (tile % ctx->tiles_x) * kTileSize, y0 = (tile / ctx->tiles_x) * kTileSize;
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  uint32_t live = 0;  // segments with live pixels
  for (int p = 0; p < kTilePixels; ++p) {
    const int x = x0 + (p % kTileSize), y = y0 + (p / kTileSize);
    s.px[p] = T(x);  // SegmentArg reads the first row
    const bool inside = x < W && y < H;
    s.active[p] = inside ? -1 : 0;
    live |= inside ? SegmentBit(p / kSegment) : 0;
    s.trans[p] = T(1);
    s.acc_depth[p] = T(0);
    s.last[p] = 0;
  }
  for (int c = 0; c < C; ++c) std::fill(s.acc[c], s.acc[c] + kTilePixels, T(0));

  const uint32_t begin = ctx->tile_ranges[tile], end = ctx->tile_ranges[tile + 1];
  const V max_alpha = Splat8<V>(T(kMaxAlpha)), min_trans = Splat8<V>(T(kMinTransmittance)), zero = Splat8<V>(T(0)),
          one = Splat8<V>(T(1));
  for (uint32_t k = begin; k < end && live != 0; ++k) {
    const uint32_t g = ctx->tile_lists[k];  // depth rank: records are read in increasing order
    if (k + kPrefetchAhead < end) PrefetchRecord(ctx, ctx->tile_lists[k + kPrefetchAhead], C);
    const T* P = ctx->packed.data() + static_cast<size_t>(g) * kPackStride;
    uint32_t todo = FootprintSegments(P, x0, y0) & live;
    const TileRecord<T> R = TileRecord<T>::Load(P);
    if (todo != 0) todo &= SpanSegments(R.conic, R.shape, R.mx, R.my, x0, y0);
    // Kept for the backward: the segments it needs at k are a subset (a
    // pixel whose last contributor comes after k was live at k).
    ctx->tile_masks[k] = todo;
    if (todo == 0) continue;
    const V z = Splat8<V>(R.depth);
    (void)z;
    const M index = Splat8<M>(static_cast<typename Simd8<T>::Int>(k - begin + 1));
    const T* col = colors + static_cast<size_t>(g) * C;
    V colv[kC > 0 ? kC : 1];
    for (int c = 0; c < (kC > 0 ? kC : 1); ++c) colv[c] = Splat8<V>(kC > 0 ? col[c] : T(0));
    (void)colv;
    // First pass: alpha and where it may composite, for every segment. The
    // segments are independent here (no chain through the pixels' state), so
    // the core overlaps them; the chain from the exponent to alpha is what
    // bounds the kernel when it is interleaved with the compositing.
    SegmentArg<T> arg;
    arg.Init(R, s.px, y0, todo, ctx->kernel_flags);
    // Lanes that may not composite get alpha 0 (alpha >= 1/255 where they may).
    arg.ForEachRow(todo, [&](int seg, const V& raw, const M& ok) {
      Store8(s.alpha + seg * kSegment, Select8(ok, Min8(raw, max_alpha), zero));
    });
    // Second pass: compositing.
    int num_touched = 0;
    for (; todo != 0; todo &= todo - 1) {
      const int seg = __builtin_ctz(todo);
      const int p0 = seg * kSegment;
      const V alpha = Load8<V>(s.alpha + p0);
      // ok = may composite, stop = ends the pixel (the Gaussian is not
      // composited), contrib = ok and not stop.
      const M active = Load8<M>(s.active + p0);
      const M ok = active & (alpha > zero);
      const V trans = Load8<V>(s.trans + p0);
      const V test_t = trans * (one - alpha);
      const M stop = ok & (test_t < min_trans);
      const M contrib = ok & ~stop;
      const V weight = Select8(contrib, alpha, zero);
      if constexpr (kC == 0) {  // kept for the second pass of the generic width
        Store8(s.weight_alpha + p0, weight);
        Store8(s.trans_before + p0, trans);
      }
      Store8(s.trans + p0, Select8(contrib, test_t, trans));
      const M still = active & ~stop;
      Store8(s.active + p0, still);
      // Indices only grow along the list: the last contributor is the latest.
      Store8(s.last + p0, Select8(contrib, index, Load8<M>(s.last + p0)));
      if constexpr (kC > 0) {  // fused for the common widths
        const V wt = weight * trans;
        for (int c = 0; c < kC; ++c) Store8(s.acc[c] + p0, Load8<V>(s.acc[c] + p0) + colv[c] * wt);
        if constexpr (kDepth) Store8(s.acc_depth + p0, Load8<V>(s.acc_depth + p0) + z * wt);
      } else {
        s.touched[num_touched] = seg;
        num_touched += Any8(contrib) ? 1 : 0;
      }
      live &= Any8(still) ? kAllSegments : ~SegmentBit(seg);
    }
  if constexpr (kC == 0) {  // any width: a second pass over the touched segments
      for (int t = 0; t < num_touched; ++t) {
        const int p0 = s.touched[t] * kSegment;
        for (int c = 0; c < C; ++c) AccumulateSegment(s.acc[c] + p0, s.weight_alpha + p0, s.trans_before + p0, col[c]);
        if constexpr (kDepth) AccumulateSegment(s.acc_depth + p0, s.weight_alpha + p0, s.trans_before + p0, R.depth);
      }
    }
  }

  // The tile's values (finished in place in the scratch), then row copies.
  const size_t plane = static_cast<size_t>(W) * H;
  for (int c = 0; c < C; ++c) {
    const T bg = background[c];
    for (int p = 0; p < kTilePixels; ++p) s.acc[c][p] += s.trans[p] * bg;
    ScatterTile(s.acc[c], W, H, x0, y0, out->image.data() + c * plane);
  }
  if constexpr (kDepth) ScatterTile(s.acc_depth, W, H, x0, y0, out->depth.data());
  ScatterTile(s.trans, W, H, x0, y0, ctx->final_transmittance.data());
  for (int p = 0; p < kTilePixels; ++p) s.trans[p] = T(1) - s.trans[p];
  ScatterTile(s.trans, W, H, x0, y0, out->alpha.data());
  for (int p = 0; p < kTilePixels; ++p) s.last_u[p] = static_cast<uint32_t>(s.last[p]);
  ScatterTile(s.last_u, W, H, x0, y0, ctx->num_contrib.data());
}

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
