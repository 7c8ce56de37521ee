// Instantiates the tile kernels of tile_kernels.h for one ISA namespace
// (internal; included once per ISA translation unit after tile_kernels.h).
#include <algorithm>

#include "carf/core/thread_pool.h"

namespace carf::splat::cpu::CARF_TILE_NAMESPACE {

template <typename T>
void ForwardAllTiles(const T* colors, const T* background, RasterContext<T>* ctx, RasterOutput<T>* out) {
  const int C = ctx->channels;
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  auto run = [&](auto kernel) {
    ThreadPool::Global().ParallelForChunks(0, num_tiles, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
      for (std::ptrdiff_t t = b; t < e; ++t) kernel(static_cast<int>(t), C, colors, background, ctx, out);
    });
  };
  const bool depth = ctx->render_depth;
  switch (C) {
    case 1: depth ? run(ForwardTile<T, 1, true>) : run(ForwardTile<T, 1, false>); break;
    case 3: depth ? run(ForwardTile<T, 3, true>) : run(ForwardTile<T, 3, false>); break;
    default: depth ? run(ForwardTile<T, 0, true>) : run(ForwardTile<T, 0, false>); break;
  }
}

template <typename T>
void BackwardAllTiles(const T* colors, const T* background, const RasterOutputGrads<T>& og, RasterContext<T>* ctx) {
  const int C = ctx->channels;
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(kGColor + C);
  // Work mapping: tiles are dealt to `bands` (one per pool thread) in a fixed
  // stride, band k taking tiles k, k + bands, ... in increasing order, and
  // each band accumulates into its own gradient buffer. Which thread runs a
  // band does not matter, so the per-Gaussian sums (reduced over bands in
  // order by the preprocess backward) are bit-identical from run to run: this
  // is what makes training resumable bit for bit. The stride keeps the load
  // balanced when the work concentrates in the image centre.
  const int bands = static_cast<int>(ctx->slot_grads.size() / std::max<size_t>(1, slot_size));
  auto run = [&](auto kernel) {
    ThreadPool::Global().ParallelFor(0, bands, [&](std::ptrdiff_t band) {
      T* buf = ctx->slot_grads.data() + slot_size * band;
      std::fill_n(buf, slot_size, T(0));
      for (int t = static_cast<int>(band); t < num_tiles; t += bands) kernel(t, C, colors, background, og, ctx, buf);
    });
  };
  switch (C) {
    case 1: run(BackwardTile<T, 1>); break;
    case 3: run(BackwardTile<T, 3>); break;
    default: run(BackwardTile<T, 0>); break;
  }
}

template <typename T>
void BackwardChannelsAllTiles(const RasterOutputGrads<T>& og, RasterContext<T>* ctx) {
  const int C = ctx->channels;
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(C);
  // The band mapping of BackwardAllTiles (deterministic sums).
  const int bands = static_cast<int>(ctx->slot_grads.size() / std::max<size_t>(1, slot_size));
  auto run = [&](auto kernel) {
    ThreadPool::Global().ParallelFor(0, bands, [&](std::ptrdiff_t band) {
      T* buf = ctx->slot_grads.data() + slot_size * band;
      std::fill_n(buf, slot_size, T(0));
      for (int t = static_cast<int>(band); t < num_tiles; t += bands) kernel(t, C, og, ctx, buf);
    });
  };
  switch (C) {
    case 1: run(BackwardChannelsTile<T, 1>); break;
    case 3: run(BackwardChannelsTile<T, 3>); break;
    default: run(BackwardChannelsTile<T, 0>); break;
  }
}

template <typename T>
void CaptureWeightsAllTiles(int pass, const RasterContext<T>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                            float* weights) {
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  ThreadPool::Global().ParallelForChunks(0, num_tiles, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t t = b; t < e; ++t) CaptureWeightsTile(static_cast<int>(t), pass, ctx, counts_or_cursor, ids, weights);
  });
}

template void BackwardChannelsAllTiles<float>(const RasterOutputGrads<float>&, RasterContext<float>*);
template void BackwardChannelsAllTiles<double>(const RasterOutputGrads<double>&, RasterContext<double>*);
template void CaptureWeightsAllTiles<float>(int, const RasterContext<float>*, uint64_t*, uint32_t*, float*);
template void ForwardAllTiles<float>(const float*, const float*, RasterContext<float>*, RasterOutput<float>*);
template void ForwardAllTiles<double>(const double*, const double*, RasterContext<double>*, RasterOutput<double>*);
template void BackwardAllTiles<float>(const float*, const float*, const RasterOutputGrads<float>&,
                                      RasterContext<float>*);
template void BackwardAllTiles<double>(const double*, const double*, const RasterOutputGrads<double>&,
                                       RasterContext<double>*);

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
