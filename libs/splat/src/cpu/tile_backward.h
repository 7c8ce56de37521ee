// The backward tile kernel: back to front from each pixel's last
// contributor. Internal, a part of tile_kernels.h: include that, not this.
#pragma once

#include "cpu/tile_common.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

// The tile's segments ordered by seg_last (ties in any order: callers only
// compare against it), by insertion: 32 values, and no out-of-line std::sort
// instantiation (whose comparator calls would not be inlined into it in the
// AVX2 unit, where the library keeps the baseline target).
inline void SegmentsByLast(const uint32_t* seg_last, bool decreasing, int order[kSegments]) {
  for (int i = 0; i < kSegments; ++i) {
    int j = i;
    for (; j > 0; --j) {
      const uint32_t prev = seg_last[order[j - 1]];
      if (decreasing ? prev >= seg_last[i] : prev <= seg_last[i]) break;
      order[j] = order[j - 1];
    }
    order[j] = i;
  }
}

// Per tile pixel p of the tile at (x0, y0): its coordinates and the 1-based
// list position of its last contributor (0 outside the image), the maximum of
// those per segment; returns the maximum over the tile.
template <typename T, typename Int>
inline uint32_t LoadTilePixels(const RasterContext<T>* ctx, int x0, int y0, T* px, T* py, Int* last,
                               uint32_t* seg_last) {
  alignas(64) uint32_t l[kTilePixels];
  GatherTile(ctx->num_contrib.data(), ctx->width, ctx->height, x0, y0, uint32_t(0), l);
  uint32_t max_last = 0;
  for (int seg = 0; seg < kSegments; ++seg) {
    uint32_t m = 0;
    for (int i = 0; i < kSegment; ++i) m = std::max(m, l[seg * kSegment + i]);
    seg_last[seg] = m;
    max_last = std::max(max_last, m);
  }
  for (int p = 0; p < kTilePixels; ++p) {
    px[p] = T(x0 + (p % kTileSize));
    py[p] = T(y0 + (p / kTileSize));
    last[p] = static_cast<Int>(l[p]);
  }
  return max_last;
}

template <typename T>
struct BackwardScratch {
  alignas(64) T px[kTilePixels];
  alignas(64) T py[kTilePixels];
  alignas(64) T trans[kTilePixels];
  // sum over the Gaussians j behind the current one of (c_j . dL/dpix) w_j,
  // plus T_final (bg . dL/dpix) (see BackwardGaussianFused).
  alignas(64) T behind[kTilePixels];
  // Generic width: per-lane values of the current Gaussian (alpha: also the
  // fused path's, 0 where the Gaussian does not contribute).
  alignas(64) T ok[kTilePixels];
  alignas(64) T alpha[kTilePixels];
  alignas(64) T trans_i[kTilePixels];
  alignas(64) T gauss[kTilePixels];
  alignas(64) T cdot[kTilePixels];  // c_i . dL/dpix
  // Generic width: per-lane w_i = alpha_i T_i where Gaussian i contributes (else 0).
  alignas(64) T w_lane[kTilePixels];
  // Fused path: 1 / (1 - alpha) (its first pass).
  alignas(64) T inv_one_minus[kTilePixels];
  alignas(64) typename Simd8<T>::Int last[kTilePixels];
  alignas(64) T dpix[kMaxBackwardChannels][kTilePixels];
  uint32_t seg_last[kSegments];  // max over the segment's pixels of last
  int touched[kSegments];
};

template <typename T>
inline T LaneSum(const T* lanes) {
  T s = T(0);
  for (int l = 0; l < kSegment; ++l) s += lanes[l];
  return s;
}

// One channel of the generic-width backward for Gaussian i over one
// segment: adds value dL/dpix to c_i . dL/dpix and w_i dL/dpix to the
// channel value's gradient lanes.
template <typename T>
inline void ChannelSegment(T* __restrict cdot, T* __restrict lanes, const T* __restrict dp, const T* __restrict w,
                           T value) {
  for (int l = 0; l < kSegment; ++l) {
    cdot[l] += value * dp[l];
    lanes[l] += w[l] * dp[l];
  }
}

template <typename T>
inline T ChannelPass(BackwardScratch<T>& s, int num_touched, int c, T value) {
  alignas(64) T lanes[kSegment] = {};
  for (int t = 0; t < num_touched; ++t) {
    const int p0 = s.touched[t] * kSegment;
    ChannelSegment(s.cdot + p0, lanes, s.dpix[c] + p0, s.w_lane + p0, value);
  }
  return LaneSum(lanes);
}

// The backward of one Gaussian over its segments, all channels fused (the
// common widths C = 1, 3), in two loops (see below). With kDepthAlpha,
// depth and alpha ride along as channels C and C + 1 (zero gradients for
// the one that has no loss).
//
// The channels enter dL/dalpha only through their dot product with dL/dpix,
// so instead of the reference's per-channel recursion of the normalised
// colour behind each Gaussian the kernel keeps one value per pixel,
//   behind_i = T_final (bg . dL/dpix) + sum_{j behind i} (c_j . dL/dpix) alpha_j T_j,
// and dL/dalpha_i = T_i (c_i . dL/dpix) - behind_i / (1 - alpha_i): the same
// quantity (T_i / T_{i+1} = 1 / (1 - alpha_i)), with one recursion instead of
// one per channel (as gsplat's backward, reduced over the channels). The
// generic-width path below computes the same in three passes.
template <typename T, int kC, bool kDepthAlpha>
inline void BackwardGaussianFused(BackwardScratch<T>& s, const SegmentArg<T>& arg, const T* col, T depth, T mx,
                                  const T conic[3], T opacity, uint32_t k, uint32_t todo, T* rec) {
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  constexpr int kN = kC + (kDepthAlpha ? 2 : 0);
  V value[kC + 2];
  for (int c = 0; c < kC; ++c) value[c] = Splat8<V>(col[c]);
  value[kC] = Splat8<V>(depth);
  value[kC + 1] = Splat8<V>(T(1));
  const V max_alpha = Splat8<V>(T(kMaxAlpha)), zero = Splat8<V>(T(0)), one = Splat8<V>(T(1));
  const V vmx = Splat8<V>(mx);
  const M vk = Splat8<M>(static_cast<typename Simd8<T>::Int>(k));
  // Sums over pixels of t = dL/dpower and its moments t dx, t dy,
  // t dx^2, t dx dy, t dy^2: the mean2d and conic gradients are these times
  // per-Gaussian constants, applied once after the loop. Two loops over the
  // segments: alpha and 1 / (1 - alpha) (SegmentArg::ForEach), then, per tile
  // half, the per-pixel chain (T, behind) and the sums. Within a half dx =
  // mx - px is one vector for all rows and dy = my - py one scalar per row
  // (SegmentArg's dy), so only t, t dy and t dy^2 are summed there; the
  // moments with dx are those sums times dx and dx^2 once per Gaussian (a
  // fixed order: the result is deterministic).
  arg.ForEachRow(todo, [&](int seg, const V& g, const M& ok) {
    const int p0 = seg * kSegment;
    // alpha = min(0.99, opacity G) (G = exp(power)) where Gaussian i may
    // contribute, else 0.
    const V alpha = Min8(Select8((vk < Load8<M>(s.last + p0)) & ok, g, zero), max_alpha);
    Store8(s.alpha + p0, alpha);
    Store8(s.inv_one_minus + p0, one / (one - alpha));  // one division for both uses
  });
  V l_val[kN], s_t[2], s_ty[2], s_tyy[2];
  for (int c = 0; c < kN; ++c) l_val[c] = zero;
  for (int h = 0; h < 2; ++h) {
    V a_t = zero, a_ty = zero, a_tyy = zero;
    for (uint32_t m = todo & HalfSegments(h); m != 0; m &= m - 1) {
      const int seg = __builtin_ctz(m), p0 = seg * kSegment;
      // Lanes where Gaussian i does not contribute have alpha = 0, so
      // 1 / (1 - alpha) = 1 there: T stays, w = 0 and t = 0 without selects
      // (the same bits; a zero may change its sign, which no sum sees).
      const V alpha = Load8<V>(s.alpha + p0);
      const V inv_one_minus = Load8<V>(s.inv_one_minus + p0);
      const V trans = Load8<V>(s.trans + p0);
      const V trans_i = trans * inv_one_minus;
      const V w = alpha * trans_i;
      V cdot = zero;  // c_i . dL/dpix
      for (int c = 0; c < kN; ++c) {
        const V dp = Load8<V>(s.dpix[c] + p0);
        cdot = Fma8(value[c], dp, cdot);
        l_val[c] = Fma8(w, dp, l_val[c]);
      }
      const V behind = Load8<V>(s.behind + p0);
      const V dl_da = Fnma8(behind, inv_one_minus, trans_i * cdot);
      Store8(s.behind + p0, Fma8(w, cdot, behind));
      Store8(s.trans + p0, trans_i);
      // alpha = min(0.99, opacity G): no gradient through the clamp (and
      // alpha < 0.99 is opacity G < 0.99, where alpha = opacity G).
      const V t = Select8(alpha < max_alpha, alpha * dl_da, zero);  // dL/dpower; dL/dopacity = t / opacity
      const V dy = Splat8<V>(arg.dy[seg >> 1]);
      const V ty = t * dy;
      a_t += t;
      a_ty += ty;
      a_tyy = Fma8(ty, dy, a_tyy);
    }
    s_t[h] = a_t;
    s_ty[h] = a_ty;
    s_tyy[h] = a_tyy;
  }
  const V dx0 = vmx - Load8<V>(s.px), dx1 = vmx - Load8<V>(s.px + kSegment);
  for (int c = 0; c < kC; ++c) rec[kGColor + c] += LaneSum8(l_val[c]);
  if constexpr (kDepthAlpha) rec[kGDepth] += LaneSum8(l_val[kC]);
  // dpower/dmean = -(A dx + B dy, C dy + B dx); dpower/dconic = -(dx^2 / 2, dx dy, dy^2 / 2).
  const V tx0 = s_t[0] * dx0, tx1 = s_t[1] * dx1;
  const T st = LaneSum8(s_t[0] + s_t[1]), stx = LaneSum8(tx0 + tx1), sty = LaneSum8(s_ty[0] + s_ty[1]);
  rec[kGMeanX] -= conic[0] * stx + conic[1] * sty;
  rec[kGMeanY] -= conic[2] * sty + conic[1] * stx;
  rec[kGConicA] -= T(0.5) * LaneSum8(tx0 * dx0 + tx1 * dx1);
  rec[kGConicB] -= LaneSum8(s_ty[0] * dx0 + s_ty[1] * dx1);
  rec[kGConicC] -= T(0.5) * LaneSum8(s_tyy[0] + s_tyy[1]);
  // Opacities reach the kernels only at 1/255 or more (footprints are empty below).
  rec[kGOpacity] += st / opacity;
}

// Back-to-front over the tile's list from its last contributor (T_i recovered
// as T_{i+1} / (1 - alpha), as the reference does): per Gaussian two fused
// loops over the segments it touches (C = 1, 3), or three passes (any width: masks
// and weights; per channel c_i . dL/dpix and the value gradients; alpha ->
// opacity, conic and mean2d). Sums over pixels go into 8 lanes in a fixed
// order (deterministic), then into slot[g].
template <typename T, int kC>
void BackwardTile(int tile, int runtime_c, const T* colors, const T* background, const RasterOutputGrads<T>& og,
                  RasterContext<T>* ctx, T* slot) {
  const int C = kC > 0 ? kC : runtime_c;
  const int record = kGColor + C;
  thread_local BackwardScratch<T> s;
  const int W = ctx->width, H = ctx->height;
  const size_t plane = static_cast<size_t>(W) * H;
  const int x0 = (tile % ctx->tiles_x) * kTileSize, y0 = (tile / ctx->tiles_x) * kTileSize;
  // The fused path (kC > 0) carries depth and alpha as channels C and C + 1
  // when either has a loss (zero gradients for the other); the generic path
  // carries each only when present.
  const bool depth_alpha = og.depth || og.alpha;
  const int depth_ch = kC > 0 ? (depth_alpha ? C : -1) : (og.depth ? C : -1);
  const int alpha_ch = kC > 0 ? (depth_alpha ? C + 1 : -1) : (og.alpha ? C + (og.depth ? 1 : 0) : -1);
  const uint32_t max_last = LoadTilePixels(ctx, x0, y0, s.px, s.py, s.last, s.seg_last);
  GatherTile(ctx->final_transmittance.data(), W, H, x0, y0, T(1), s.trans);
  for (int c = 0; c < C; ++c) GatherTile(og.image + c * plane, W, H, x0, y0, T(0), s.dpix[c]);
  for (int p = 0; p < kTilePixels; ++p) s.behind[p] = T(0);
  for (int c = 0; c < C; ++c) {
    const T bg = background[c];
    for (int p = 0; p < kTilePixels; ++p) s.behind[p] += bg * s.dpix[c][p];  // bg . dL/dpix
  }
  for (int p = 0; p < kTilePixels; ++p) s.behind[p] *= s.trans[p];  // T_final (bg . dL/dpix)
  auto extra = [&](int ch, const T* src) {
    if (ch < 0) return;
    if (src) {
      GatherTile(src, W, H, x0, y0, T(0), s.dpix[ch]);
    } else {
      for (int p = 0; p < kTilePixels; ++p) s.dpix[ch][p] = T(0);
    }
  };
  extra(depth_ch, og.depth);
  extra(alpha_ch, og.alpha);

  // Segments open at list position k: some pixel's last contributor is
  // after k. Walking k down opens segments in decreasing order of seg_last.
  int order[kSegments];
  SegmentsByLast(s.seg_last, /*decreasing=*/true, order);
  uint32_t open = 0;
  int opened = 0;

  const uint32_t begin = ctx->tile_ranges[tile];
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  const V max_alpha_v = Splat8<V>(T(kMaxAlpha)), zero_v = Splat8<V>(T(0)), one_v = Splat8<V>(T(1));
  const T max_alpha = T(kMaxAlpha);
  SegmentArg<T> arg;
  for (uint32_t k = max_last; k-- > 0;) {
    while (opened < kSegments && s.seg_last[order[opened]] > k) open |= SegmentBit(order[opened++]);
    // The forward's segments (footprint box, live, ellipse spans) that are open here.
    const uint32_t todo = ctx->tile_masks[begin + k] & open;
    if (todo == 0) continue;
    const uint32_t g = ctx->tile_lists[begin + k];  // depth rank: records are read in decreasing order
    if (k >= kPrefetchAhead) PrefetchRecord(ctx, ctx->tile_lists[begin + k - kPrefetchAhead], C);
    const T* P = ctx->packed.data() + static_cast<size_t>(g) * kPackStride;
    const TileRecord<T> R = TileRecord<T>::Load(P);
    const T mx = R.mx, my = R.my;
    const T* conic = R.conic;
    const T opacity = R.opacity;
    T* rec = slot + static_cast<size_t>(g) * record;
    arg.Init(R, s.px, y0, ctx->tile_masks[begin + k], ctx->kernel_flags);
    if constexpr (kC > 0) {
      const T* col = colors + static_cast<size_t>(g) * kC;
      if (depth_alpha) {
        BackwardGaussianFused<T, kC, true>(s, arg, col, R.depth, mx, conic, opacity, k, todo, rec);
      } else {
        BackwardGaussianFused<T, kC, false>(s, arg, col, R.depth, mx, conic, opacity, k, todo, rec);
      }
      continue;
    }
    // Generic width: three passes over the touched segments.
    // Pass 1: which pixels this Gaussian contributed to, and with what weight.
    int num_touched = 0;
    const M vk = Splat8<M>(static_cast<typename Simd8<T>::Int>(k));
    arg.ForEach(todo, [&](int seg, const V& raw_alpha, const M& may) {
      const int p0 = seg * kSegment;
      const V alpha = Min8(raw_alpha, max_alpha_v);
      const M ok = (vk < Load8<M>(s.last + p0)) & may;
      const V trans_i = Load8<V>(s.trans + p0) / (one_v - alpha);
      Store8(s.ok + p0, Select8(ok, one_v, zero_v));
      Store8(s.gauss + p0, raw_alpha);
      Store8(s.alpha + p0, alpha);
      Store8(s.trans_i + p0, trans_i);
      Store8(s.w_lane + p0, Select8(ok, alpha * trans_i, zero_v));
      Store8(s.cdot + p0, zero_v);
      if (Any8(ok)) s.touched[num_touched++] = seg;
    });
    if (num_touched == 0) continue;
    // Pass 2: per channel, c_i . dL/dpix and the channel value's gradient.
    const T* col = colors + static_cast<size_t>(g) * C;
    for (int c = 0; c < C; ++c) rec[kGColor + c] += ChannelPass(s, num_touched, c, col[c]);
    if (depth_ch >= 0) rec[kGDepth] += ChannelPass(s, num_touched, depth_ch, R.depth);
    if (alpha_ch >= 0) ChannelPass(s, num_touched, alpha_ch, T(1));
    // Pass 3: alpha -> opacity, conic, mean2d; advance T and `behind`.
    alignas(64) T l_mx[kSegment] = {}, l_my[kSegment] = {}, l_a[kSegment] = {}, l_b[kSegment] = {},
                  l_c[kSegment] = {}, l_op[kSegment] = {};
    for (int t = 0; t < num_touched; ++t) {
      const int p0 = s.touched[t] * kSegment;
      for (int l = 0; l < kSegment; ++l) {
        const int q = p0 + l;
        const T ok = s.ok[q];
        const T one_minus = T(1) - s.alpha[q];
        const T dl_da = s.trans_i[q] * s.cdot[q] - s.behind[q] / one_minus;
        // alpha = min(0.99, opacity G): no gradient through the clamp.
        const T raw_alpha = s.gauss[q];  // opacity G
        const T gg = (raw_alpha < max_alpha ? ok : T(0)) * (raw_alpha * dl_da);  // dL/dpower
        l_op[l] += gg;  // dL/dopacity = gg / opacity
        const T dx = mx - s.px[q], dy = my - s.py[q];
        l_mx[l] += gg * (-conic[0] * dx - conic[1] * dy);
        l_my[l] += gg * (-conic[2] * dy - conic[1] * dx);
        l_a[l] += gg * T(-0.5) * dx * dx;
        l_b[l] += gg * (-dx * dy);
        l_c[l] += gg * T(-0.5) * dy * dy;
        s.trans[q] = ok != T(0) ? s.trans_i[q] : s.trans[q];
        s.behind[q] += s.w_lane[q] * s.cdot[q];
      }
    }
    rec[kGMeanX] += LaneSum(l_mx);
    rec[kGMeanY] += LaneSum(l_my);
    rec[kGConicA] += LaneSum(l_a);
    rec[kGConicB] += LaneSum(l_b);
    rec[kGConicC] += LaneSum(l_c);
    rec[kGOpacity] += LaneSum(l_op) / opacity;
  }
}

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
