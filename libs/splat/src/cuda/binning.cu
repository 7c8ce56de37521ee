// Tile binning on the device: one (tile, depth) key per (Gaussian, tile)
// pair, sorted by a CUB radix sort, then each tile's range of the sorted list.
//
// Work mapping: an inclusive scan of the per-Gaussian tile counts gives each
// Gaussian its place in the pair list; one thread per Gaussian writes its
// pairs (tiles in row order); one thread per sorted pair marks the tile
// boundaries. The key is tile << 32 | the depth's float bits (depths are >
// 0.2, so the bits order like the values). The radix sort is stable and the
// pairs are written in Gaussian order, so each tile's list is in (depth,
// index) order: the CPU backend's order and the reference's.
#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>

#include "cuda/raster_state.h"

namespace carf::splat::cuda {
namespace {

__global__ void WritePairsKernel(size_t n, int tiles_x, const float* __restrict__ depths,
                                 const int* __restrict__ bins, const uint32_t* __restrict__ touched,
                                 const uint32_t* __restrict__ offsets, uint64_t* __restrict__ keys,
                                 uint32_t* __restrict__ ids) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n || touched[i] == 0) return;
  uint32_t out = offsets[i] - touched[i];
  const uint64_t depth_bits = __float_as_uint(depths[i]);
  const int* b = bins + i * 4;
  for (int ty = b[1]; ty < b[3]; ++ty) {
    for (int tx = b[0]; tx < b[2]; ++tx) {
      keys[out] = (static_cast<uint64_t>(ty * tiles_x + tx) << 32) | depth_bits;
      ids[out] = static_cast<uint32_t>(i);
      ++out;
    }
  }
}

__global__ void TileRangesKernel(size_t entries, const uint64_t* __restrict__ keys, uint32_t* __restrict__ ranges) {
  const size_t e = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (e >= entries) return;
  const uint32_t tile = static_cast<uint32_t>(keys[e] >> 32);
  if (e == 0) {
    ranges[tile * 2] = 0;
  } else {
    const uint32_t prev = static_cast<uint32_t>(keys[e - 1] >> 32);
    if (prev != tile) {
      ranges[prev * 2 + 1] = static_cast<uint32_t>(e);
      ranges[tile * 2] = static_cast<uint32_t>(e);
    }
  }
  if (e == entries - 1) ranges[tile * 2 + 1] = static_cast<uint32_t>(entries);
}

// Bits needed for tile indices 0 .. tiles - 1.
int TileBits(int tiles) {
  int bits = 0;
  while (bits < 32 && (static_cast<uint64_t>(1) << bits) < static_cast<uint64_t>(tiles)) ++bits;
  return bits;
}

}  // namespace

void BinGaussians(RasterState& s) {
  const size_t n = s.n;
  const int tiles = s.tiles_x * s.tiles_y;
  s.tile_ranges.Zero(static_cast<size_t>(tiles) * 2);  // tiles without pairs: empty [0, 0)
  s.num_entries = 0;
  if (n == 0) return;
  s.offsets.Reserve(n);
  size_t scratch = 0;
  CARF_CUDA_CHECK(cub::DeviceScan::InclusiveSum(nullptr, scratch, s.touched.data(), s.offsets.data(), n));
  CARF_CUDA_CHECK(cub::DeviceScan::InclusiveSum(s.cub_scratch.Reserve(scratch), scratch, s.touched.data(),
                                                s.offsets.data(), n));
  uint32_t total = 0;
  CARF_CUDA_CHECK(cudaMemcpy(&total, s.offsets.data() + n - 1, sizeof(uint32_t), cudaMemcpyDeviceToHost));
  s.num_entries = total;
  if (total == 0) return;
  s.keys.Reserve(total);
  s.ids.Reserve(total);
  s.keys_sorted.Reserve(total);
  s.ids_sorted.Reserve(total);
  CARF_LAUNCH(WritePairsKernel, BlocksFor(n), 256)(n, s.tiles_x, s.depths.data(), s.bins.data(), s.touched.data(),
                                          s.offsets.data(), s.keys.data(), s.ids.data());
  CARF_CUDA_CHECK_LAUNCH("WritePairsKernel");
  const int end_bit = 32 + TileBits(tiles);
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, scratch, s.keys.data(), s.keys_sorted.data(),
                                                  s.ids.data(), s.ids_sorted.data(), total, 0, end_bit));
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(s.cub_scratch.Reserve(scratch), scratch, s.keys.data(),
                                                  s.keys_sorted.data(), s.ids.data(), s.ids_sorted.data(), total,
                                                  0, end_bit));
  CARF_LAUNCH(TileRangesKernel, BlocksFor(total), 256)(total, s.keys_sorted.data(), s.tile_ranges.data());
  CARF_CUDA_CHECK_LAUNCH("TileRangesKernel");
}

}  // namespace carf::splat::cuda
