// What every per-tile kernel of the CUDA backend (forward.cu, backward.cu)
// knows about its thread: one block of 16 x 16 threads per tile, one thread
// per pixel (internal; nvcc only).
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "carf/splat/math/compositing.h"

namespace carf::splat::cuda {

constexpr int kTileBlock = kTileSize * kTileSize;

struct TilePixel {
  int px, py;        // the pixel
  int rank, lane;    // the thread in its block and in its warp
  bool inside;       // the pixel is in the image (edge tiles have threads outside)
  uint32_t begin, end;  // the tile's range of the sorted (tile, depth) list
  size_t plane, pix;    // H x W, and the pixel's index (0 outside)

  __device__ TilePixel(int tiles_x, int width, int height, const uint32_t* ranges) {
    const uint32_t tile = blockIdx.y * tiles_x + blockIdx.x;
    px = blockIdx.x * kTileSize + threadIdx.x;
    py = blockIdx.y * kTileSize + threadIdx.y;
    rank = threadIdx.y * kTileSize + threadIdx.x;
    lane = rank % 32;
    inside = px < width && py < height;
    begin = ranges[tile * 2];
    end = ranges[tile * 2 + 1];
    plane = static_cast<size_t>(width) * height;
    pix = inside ? static_cast<size_t>(py) * width + px : 0;
  }
};

// Calls launch(std::integral_constant<int, K>) with K = C for the widths that
// have compiled-in kernels (1, 3) and K = 0 (run-time width) otherwise.
template <typename F>
void ForChannelCount(int C, F&& launch) {
  if (C == 1) {
    launch(std::integral_constant<int, 1>{});
  } else if (C == 3) {
    launch(std::integral_constant<int, 3>{});
  } else {
    launch(std::integral_constant<int, 0>{});
  }
}

}  // namespace carf::splat::cuda
