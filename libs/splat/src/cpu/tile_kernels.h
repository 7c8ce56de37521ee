// The per-tile compositing kernels, forward and backward (internal; included
// by tiles.cc for the baseline ISA and by tiles_avx2.cc compiled for AVX2,
// each inside its own namespace, so that one source serves both).
//
// Work mapping: one call handles one 16x16 tile on one thread. A tile is 32
// segments of 8 pixels (half rows), one bit each in a 32-bit mask. For each
// Gaussian of the tile's list the kernel intersects the segments of its
// footprint box with those that still have work (forward: live pixels;
// backward: pixels whose last contributor comes later) and skips the Gaussian
// when nothing is left; otherwise it computes, per row, the exact pixel span
// of the ellipse where alpha can reach 1/255 (plus a margin), and runs a
// fixed 8-wide, branch-free loop over each remaining segment that a span meets.
// Everything else is skipped: those pixels would skip this Gaussian anyway
// (alpha < 1/255, or the pixel has stopped), so each pixel sees the
// reference's sequence of Gaussians (up to float rounding in the 1/255 test:
// the kernels test the exponent, or the factored product, not std::exp). Per-pixel state lives in a
// thread-local scratch; tiles write disjoint pixels (forward) or their own
// slot's gradient records (backward): no hazards.
//
// Requires: CARF_TILE_NAMESPACE defined to the namespace to put these in.
// A header added to the includes below must also be included by
// tiles_avx2.cc before its target pragma (so that the library's inline
// functions keep the baseline target; see there).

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

// Entry points of this ISA: all tiles of one call.
template <typename T>
void ForwardAllTiles(const T* colors, const T* background, RasterContext<T>* ctx, RasterOutput<T>* out);
template <typename T>
void BackwardAllTiles(const T* colors, const T* background, const RasterOutputGrads<T>& og, RasterContext<T>* ctx);
template <typename T>
void BackwardChannelsAllTiles(const RasterOutputGrads<T>& og, RasterContext<T>* ctx);
template <typename T>
void CaptureWeightsAllTiles(int pass, const RasterContext<T>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                            float* weights);

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
