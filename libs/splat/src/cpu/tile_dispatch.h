// Instantiates the tile kernels of tile_kernels.h for one ISA namespace
// (internal; included once per ISA translation unit after tile_kernels.h).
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
  switch (C) {
    case 1: run(ForwardTile<T, 1>); break;
    case 3: run(ForwardTile<T, 3>); break;
    default: run(ForwardTile<T, 0>); break;
  }
}

template <typename T>
void BackwardAllTiles(const T* colors, const T* background, const RasterOutputGrads<T>& og, RasterContext<T>* ctx) {
  const int C = ctx->channels;
  const int num_tiles = ctx->tiles_x * ctx->tiles_y;
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(kGColor + C);
  auto run = [&](auto kernel) {
    ThreadPool::Global().ParallelForChunks(0, num_tiles, [&](std::ptrdiff_t b, std::ptrdiff_t e, int slot) {
      T* buf = ctx->slot_grads.data() + slot_size * slot;
      for (std::ptrdiff_t t = b; t < e; ++t) kernel(static_cast<int>(t), C, colors, background, og, ctx, buf);
    });
  };
  switch (C) {
    case 1: run(BackwardTile<T, 1>); break;
    case 3: run(BackwardTile<T, 3>); break;
    default: run(BackwardTile<T, 0>); break;
  }
}

template void ForwardAllTiles<float>(const float*, const float*, RasterContext<float>*, RasterOutput<float>*);
template void ForwardAllTiles<double>(const double*, const double*, RasterContext<double>*, RasterOutput<double>*);
template void BackwardAllTiles<float>(const float*, const float*, const RasterOutputGrads<float>&,
                                      RasterContext<float>*);
template void BackwardAllTiles<double>(const double*, const double*, const RasterOutputGrads<double>&,
                                       RasterContext<double>*);

}  // namespace carf::splat::cpu::CARF_TILE_NAMESPACE
