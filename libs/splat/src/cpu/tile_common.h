// The tile kernels' shared pieces: the packed record, segment masks, the
// alpha evaluation of a segment (SegmentArg), tile gather and scatter.
// Internal, a part of tile_kernels.h (which gathers the passes inside each
// ISA's namespace and target region): include tile_kernels.h, not this.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "carf/splat/math/compositing.h"
#include "cpu/cpu_rasterizer.h"
#include "cpu/simd8.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

constexpr int kTilePixels = kTileSize * kTileSize;
constexpr int kSegment = 8;
constexpr int kSegments = kTilePixels / kSegment;
constexpr int kMaxBackwardChannels = kMaxChannels + 2;  // + depth + alpha
static_assert(kTileSize == 2 * kSegment, "two segments per tile row");

// Per-Gaussian record of the compositing stage, in depth-rank order so that a
// tile's list walks memory forwards (RasterContext::packed, kPackStride T per
// rank; the pixel box is stored as exact small integers).
constexpr int kPackMean = 0, kPackConic = 2, kPackOpacity = 5, kPackDepth = 6, kPackShape = 7, kPackBox = 10,
              kPackLnOpacity = 14;
static_assert(kPackLnOpacity + 1 <= kPackStride, "pack layout");

// The quadratic-form level of the 1/255 cut-off with a safety margin.
template <typename T>
inline T CutoffLevel(T opacity) {
  return T(2) * std::log(opacity * T(255)) + T(0.05);
}

// Per-Gaussian constants of SpanSegments: the level, -B / A (where along a
// row the form is smallest, per unit of dy) and C.
template <typename T>
inline void SpanShape(const T conic[3], T opacity, T shape[3]) {
  shape[0] = CutoffLevel(opacity);
  shape[1] = -conic[1] / conic[0];
  shape[2] = conic[2];
}

// Segment masks: bit 2 * row + half stands for the 8 pixels of tile row
// `row`, columns [8 half, 8 half + 8). Per Gaussian the kernels intersect the
// segments of its footprint box with the segments that still have work, and
// skip the Gaussian (no span arithmetic at all) when nothing is left: behind
// saturated pixels most of a tile's list costs one AND.
constexpr uint32_t kAllSegments = 0xFFFFFFFFu;
static_assert(kSegments == 32, "one bit per segment");

constexpr uint32_t SegmentBit(int seg) { return uint32_t(1) << seg; }

// The segments of tile half h (columns 8h .. 8h + 7) in every row.
constexpr uint32_t HalfSegments(int h) { return h == 0 ? 0x55555555u : 0xAAAAAAAAu; }

// Segments meeting the tile-local box [lx0, lx1) x [ly0, ly1).
inline uint32_t BoxSegments(int lx0, int lx1, int ly0, int ly1) {
  if (lx1 <= lx0 || ly1 <= ly0) return 0;
  const uint64_t rows = ((uint64_t(1) << (2 * ly1)) - 1) & ~((uint64_t(1) << (2 * ly0)) - 1);
  uint32_t halves = 0;
  if (lx0 < kSegment) halves |= HalfSegments(0);
  if (lx1 > kSegment) halves |= HalfSegments(1);
  return static_cast<uint32_t>(rows) & halves;
}

// The segments of the tile that the ellipse A dx^2 + 2B dx dy + C dy^2 <=
// level (dx = mx - px, dy = my - py) meets, as a SegmentBit mask: per tile
// row and half, whether the form's minimum over the half's columns (a
// continuous interval, widened by 1e-3 px, so a superset of its pixels) is
// within the level. Along a row the form is a parabola in dx, smallest at
// dx = -B dy / A: clamped to the interval, one evaluation per row and half,
// no square root. `shape` holds SpanShape's constants (level, -B / A, C).
// Branch-free over all 16 rows so that it vectorises; rows outside the
// footprint box are masked out by the caller. Called once per Gaussian and
// tile by the forward (the backward reuses its masks); kept out of line, the
// configuration that was measured (inlined into the auto-vectorised loops of
// the time, it left a whole kernel scalar).
template <typename T>
__attribute__((noinline)) uint32_t SpanSegments(const T conic[3], const T shape[3], T mx, T my, int x0, int y0) {
  alignas(64) int32_t bits[kTileSize];
  constexpr T kMargin = T(1e-3);
  // dx over half h: [mx - x0 - 8h - 7, mx - x0 - 8h], widened by the margin.
  const T hi0 = mx - T(x0) + kMargin, lo0 = hi0 - T(kSegment - 1) - T(2) * kMargin;
  const T hi1 = hi0 - T(kSegment), lo1 = lo0 - T(kSegment);
  const T a = conic[0], b2 = T(2) * conic[1];
  for (int ly = 0; ly < kTileSize; ++ly) {
    const T dy = my - T(y0 + ly);
    const T at = shape[1] * dy, cyy = shape[2] * dy * dy, by = b2 * dy;
    const T d0 = std::min(std::max(at, lo0), hi0), d1 = std::min(std::max(at, lo1), hi1);
    const T q0 = (a * d0 + by) * d0 + cyy, q1 = (a * d1 + by) * d1 + cyy;
    bits[ly] = (q0 <= shape[0] ? 1 : 0) | (q1 <= shape[0] ? 2 : 0);
  }
  uint32_t mask = 0;
  for (int ly = 0; ly < kTileSize; ++ly) mask |= static_cast<uint32_t>(bits[ly]) << (2 * ly);
  return mask;
}

// One packed compositing record (PackRecords layout) unpacked, shared by the
// forward and backward kernels so both read the layout one way.
template <typename T>
struct TileRecord {
  T mx, my;
  T conic[3];
  T opacity;
  T shape[3];
  T depth;
  T ln_opacity;

  static TileRecord Load(const T* P) {
    TileRecord r;
    r.mx = P[kPackMean];
    r.my = P[kPackMean + 1];
    for (int i = 0; i < 3; ++i) r.conic[i] = P[kPackConic + i];
    r.opacity = P[kPackOpacity];
    for (int i = 0; i < 3; ++i) r.shape[i] = P[kPackShape + i];
    r.depth = P[kPackDepth];
    r.ln_opacity = P[kPackLnOpacity];
    return r;
  }
};

// alpha of one Gaussian on the segments of one tile. The exponent argument is
//   u = s (power + ln opacity),  s = kArgScale<T> (simd8.h),
// so that alpha before its 0.99 clamp is AlphaFromArg8(u) = opacity exp(power).
// With dx = mx - px, dy = my - py the power -A/2 dx^2 - B dx dy - C/2 dy^2 is
// split into what depends on the column and on the row: per tile half h
// (columns 8h .. 8h + 7) the lane vectors hx = -s A/2 dx^2 + s ln opacity and
// bx = s B dx, per tile row r the scalars dy and cy = -s C/2 dy^2, and
//   u = (hx - bx dy) + cy,
// three operations per segment, with the opacity and the 1/8 of the exp
// folded in (once per Gaussian and tile).
//
// Factored form. The same split makes alpha a product of a part that depends
// on the row and one that changes by a constant factor from row to row (dy
// falls by 1 per row):
//   alpha = q_r exp(cy_r / s),  q_r = exp((hx - bx dy_r) / s),  q_{r+1} = q_r exp(bx / s),
// per half h (vectors) and row r: two vector exps per half and one per 8 rows
// for the whole entry, then one multiplication per segment instead of the
// exp's chain. Used when the entry has kMinFactoredSegments segments or more
// and the cross term stays small, |B dx dy| <= kFactoredBound over the tile's
// columns and the entry's rows: then, wherever alpha can reach 1/255, q and
// exp(bx / s) stay between exp(-30) and exp(16) (elsewhere clamping at
// exp(-30) keeps alpha below 1/255), nothing overflows, and rounding
// stays near that of the exponent's own terms (tests/splat measure it);
// otherwise (elongated Gaussians far from the tile's rows) the exponent form.
// In the factored form the lanes that may composite are those with alpha >=
// 1/255 (the reference's guard power > 0 only catches rounding there).
//
// The forward, both backwards and the replay evaluate each entry the same way
// (the choice depends on the forward's segments of the entry, kept in
// tile_masks, and on the setting it recorded in kernel_flags), so each sees the forward's alpha and masks bit for bit (the
// backward recovers T by dividing by 1 - alpha: it must meet exactly the
// Gaussians the forward composited).
constexpr int kMinFactoredSegments = 8;
constexpr double kFactoredBound = 8.0;
constexpr double kFactoredFloor = -30.0;  // exp(-30 + 16) < 1/255: clamping below it changes no mask

template <typename T>
struct SegmentArg {
  using V = typename Simd8<T>::V;
  using M = typename Simd8<T>::M;
  V hx[2], bx[2];
  V ln_op;   // s ln opacity: u <= ln_op is power <= 0 (the reference's guard)
  V ln_min;  // s ln(1/255): u >= ln_min is alpha >= 1/255
  alignas(64) T dy[kTileSize];
  alignas(64) T cy[kTileSize];
  bool factored = false;
  // Factored: q_r = exp((hx - bx dy_r) / s) per half is q0 at row r0, times
  // w = exp(bx / s) per row below it (ForEach walks it down).
  int r0 = 0;
  V q0[2], w[2];
  alignas(64) T row_exp[kTileSize];  // factored: exp(cy_r / s)

  // px: the tile's pixel x coordinates (its first row is read); y0: its first
  // row; mask: the forward's segments of this entry (tile_masks), which fix
  // the form and the rows' walk; flags: the forward's kernel_flags. The
  // factored start values are computed for both halves and all rows, whichever
  // segments the caller evaluates: six vector exps without a branch on the
  // segments cost less than the mispredicted branches that would skip some.
  void Init(const TileRecord<T>& R, const T* px, int y0, uint32_t mask, uint32_t flags) {
    constexpr T sc = kArgScale<T>;
    ln_op = Splat8<V>(sc * R.ln_opacity);
    ln_min = Splat8<V>(sc * std::log(T(kMinAlpha)));
    const V mx = Splat8<V>(R.mx), ha = Splat8<V>(T(-0.5) * sc * R.conic[0]), b = Splat8<V>(sc * R.conic[1]);
    for (int h = 0; h < 2; ++h) {
      const V dx = mx - Load8<V>(px + h * kSegment);
      hx[h] = Fma8(ha * dx, dx, ln_op);
      bx[h] = b * dx;
    }
    const T hc = T(-0.5) * sc * R.conic[2];
    for (int r = 0; r < kTileSize; ++r) {
      dy[r] = R.my - T(y0 + r);
      cy[r] = hc * dy[r] * dy[r];
    }
    factored = false;
    if (__builtin_popcount(mask) < kMinFactoredSegments || (flags & kKernelFactoredAlpha) == 0) return;
    r0 = __builtin_ctz(mask) >> 1;
    const int r1 = (31 - __builtin_clz(mask)) >> 1;
    constexpr T inv = T(1) / sc;
    // |B dx dy| over the tile's columns and the entry's rows (linear in each:
    // the extremes are at the ends).
    const T max_dx = std::max(std::abs(R.mx - px[0]), std::abs(R.mx - px[kTileSize - 1]));
    const T max_dy = std::max(std::abs(dy[r0]), std::abs(dy[r1]));
    if (!(std::abs(R.conic[1]) * max_dx * max_dy <= T(kFactoredBound))) return;  // also false for NaN
    factored = true;
    const V floor = Splat8<V>(T(kFactoredFloor));
    for (int h = 0; h < 2; ++h) {
      const V b_inv = bx[h] * inv;
      // exp((hx - bx dy_r) / s) at row r0; dy falls by 1 per row below it.
      q0[h] = ExpWide8(Max8(Fma8(b_inv, Splat8<V>(-dy[r0]), hx[h] * inv), floor));
      w[h] = ExpWide8(b_inv);
    }
    for (int r8 = 0; r8 < kTileSize; r8 += kSegment) Store8(row_exp + r8, ExpWide8(Max8(Load8<V>(cy + r8) * inv, floor)));
  }

  V Arg(int seg) const {
    const int h = seg & 1, r = seg >> 1;
    return Fma8(bx[h], Splat8<V>(-dy[r]), hx[h]) + Splat8<V>(cy[r]);
  }

  // The lanes that may composite: power <= 0 and alpha >= 1/255.
  M Ok(const V& u) const { return (u <= ln_op) & (u >= ln_min); }

  // Calls f(seg, raw_alpha, ok) for each segment of todo (a subset of Init's
  // mask): alpha before the 0.99 clamp and the lanes that may composite. The
  // exponent form takes two segments per step, their chains interleaved.
  template <typename F>
  void ForEach(uint32_t todo, F&& f) const {
    if (factored) {
      // q walked down the rows from r0 (every row: the same products for
      // any todo), in registers.
      const V min_alpha = Splat8<V>(T(kMinAlpha));
      V q_lo = q0[0], q_hi = q0[1];
      int r = r0;
      for (uint32_t m = todo; m != 0; m &= m - 1) {
        const int seg = __builtin_ctz(m), row = seg >> 1;
        for (; r < row; ++r) {
          q_lo = q_lo * w[0];
          q_hi = q_hi * w[1];
        }
        const V raw = ((seg & 1) != 0 ? q_hi : q_lo) * Splat8<V>(row_exp[row]);
        f(seg, raw, raw >= min_alpha);
      }
      return;
    }
    ForEachExponent(todo, f);
  }

  // As ForEach, but in the factored form f is called for both segments of
  // every row from todo's first to its last (segments outside todo included,
  // with their values): a counted loop without the per-segment branches.
  // For callers whose per-segment work is cheap and harmless outside todo.
  template <typename F>
  void ForEachRow(uint32_t todo, F&& f) const {
    if (!factored) return ForEachExponent(todo, f);
    if (todo == 0) return;
    const V min_alpha = Splat8<V>(T(kMinAlpha));
    V q_lo = q0[0], q_hi = q0[1];
    const int first = __builtin_ctz(todo) >> 1, last = (31 - __builtin_clz(todo)) >> 1;
    for (int r = r0; r < first; ++r) {
      q_lo = q_lo * w[0];
      q_hi = q_hi * w[1];
    }
    for (int r = first;; ++r) {
      const V e = Splat8<V>(row_exp[r]);
      const V raw_lo = q_lo * e, raw_hi = q_hi * e;
      f(2 * r, raw_lo, raw_lo >= min_alpha);
      f(2 * r + 1, raw_hi, raw_hi >= min_alpha);
      if (r == last) break;
      q_lo = q_lo * w[0];
      q_hi = q_hi * w[1];
    }
  }

  // The exponent form of ForEach: two segments per step, their chains
  // interleaved.
  template <typename F>
  void ForEachExponent(uint32_t todo, F&& f) const {
    for (uint32_t m = todo; m != 0;) {
      const int sa = __builtin_ctz(m);
      m &= m - 1;
      const int sb = m != 0 ? __builtin_ctz(m) : -1;
      m &= m - 1;
      const V ua = Arg(sa), ub = Arg(sb >= 0 ? sb : sa);
      const V ra = AlphaFromArg8(ua), rb = AlphaFromArg8(ub);
      f(sa, ra, Ok(ua));
      if (sb >= 0) f(sb, rb, Ok(ub));
    }
  }
};

// The segments of the tile at pixel (x0, y0) that the record's footprint box
// meets (the forward's first test; the backward reuses the forward's masks).
template <typename T>
inline uint32_t FootprintSegments(const T* P, int x0, int y0) {
  const int lx0 = std::max(static_cast<int>(P[kPackBox + 0]) - x0, 0);
  const int lx1 = std::min(static_cast<int>(P[kPackBox + 2]) - x0, kTileSize);
  const int ly0 = std::max(static_cast<int>(P[kPackBox + 1]) - y0, 0);
  const int ly1 = std::min(static_cast<int>(P[kPackBox + 3]) - y0, kTileSize);
  return BoxSegments(lx0, lx1, ly0, ly1);
}

// Records of a tile's list are scattered over the rank order, and the work
// per Gaussian fills the out-of-order window, so the hardware would not start
// the next record's (cache-missing) loads in time: fetch them a few list
// entries ahead.
constexpr uint32_t kPrefetchAhead = 4;

template <typename T>
inline void PrefetchRecord(const RasterContext<T>* ctx, uint32_t rank, int channels) {
  __builtin_prefetch(ctx->packed.data() + static_cast<size_t>(rank) * kPackStride);
  __builtin_prefetch(ctx->packed_colors.data() + static_cast<size_t>(rank) * channels);
}

// The 16 x 16 window of an H x W plane at (x0, y0) into a tile array, `fill`
// where it leaves the image: row by row, contiguous copies (vectorised).
template <typename E>
inline void GatherTile(const E* plane, int W, int H, int x0, int y0, E fill, E* tile) {
  const int n = W - x0 < kTileSize ? W - x0 : kTileSize;
  for (int ly = 0; ly < kTileSize; ++ly) {
    E* __restrict dst = tile + ly * kTileSize;
    const bool row_inside = y0 + ly < H;
    const E* __restrict src = plane + (row_inside ? static_cast<size_t>(y0 + ly) * W + x0 : 0);
    const int m = row_inside ? n : 0;
    for (int i = 0; i < m; ++i) dst[i] = src[i];
    for (int i = m; i < kTileSize; ++i) dst[i] = fill;
  }
}

// The inverse: the tile's pixels inside the image into the plane.
template <typename E>
inline void ScatterTile(const E* tile, int W, int H, int x0, int y0, E* plane) {
  const int n = W - x0 < kTileSize ? W - x0 : kTileSize, rows = H - y0 < kTileSize ? H - y0 : kTileSize;
  for (int ly = 0; ly < rows; ++ly) {
    const E* __restrict src = tile + ly * kTileSize;
    E* __restrict dst = plane + static_cast<size_t>(y0 + ly) * W + x0;
    for (int i = 0; i < n; ++i) dst[i] = src[i];
  }
}

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
