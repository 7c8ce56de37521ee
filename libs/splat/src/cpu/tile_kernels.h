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
// The kernels are split by pass: tile_common.h (records, segment masks, the
// segment's alpha), tile_forward.h, tile_backward.h and tile_replay.h (fixed
// geometry: replay, channel-only backward, weight capture); this header
// gathers them and declares each ISA's entry points.
//
// Requires: CARF_TILE_NAMESPACE defined to the namespace to put these in.
// A library header added to the includes of tile_common.h must also be
// included by tiles_avx2.cc before its target pragma (so that the library's
// inline functions keep the baseline target; see there).
#pragma once

#include "cpu/tile_backward.h"
#include "cpu/tile_common.h"
#include "cpu/tile_forward.h"
#include "cpu/tile_replay.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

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
