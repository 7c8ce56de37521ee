// What every per-tile kernel of the CUDA backend (forward.cu, backward.cu)
// knows about its thread: one block of 16 x 16 threads per tile, one thread
// per pixel (internal; nvcc only).
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "carf/splat/math/compositing.h"
#include "cuda/raster_state.h"

namespace carf::splat::cuda {

constexpr int kTileBlock = kTileSize * kTileSize;

// The sorted tile lists and the per-Gaussian compositing inputs every
// per-tile kernel reads (device pointers into a RasterState).
struct TileLists {
  int width, height, tiles_x;
  const uint32_t* ranges;  // tiles x 2
  const uint32_t* ids;     // Gaussian per list entry
  const float2* mean2d;
  const float4* conic_opacity;
  const float* depths;
};

inline TileLists ListsOf(const RasterState& s) {
  return {s.width,
          s.height,
          s.tiles_x,
          s.tile_ranges.data(),
          s.ids_sorted.data(),
          reinterpret_cast<const float2*>(s.mean2d.data()),
          reinterpret_cast<const float4*>(s.conic_opacity.data()),
          s.depths.data()};
}

struct TilePixel {
  int px, py;        // the pixel
  int rank, lane;    // the thread in its block and in its warp
  bool inside;       // the pixel is in the image (edge tiles have threads outside)
  uint32_t begin, end;  // the tile's range of the sorted (tile, depth) list
  size_t plane, pix;    // H x W, and the pixel's index (0 outside)

  __device__ explicit TilePixel(const TileLists& l) : TilePixel(l.tiles_x, l.width, l.height, l.ranges) {}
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

// One batch of a tile's list in shared memory: the block's threads load one
// entry each, then every thread walks the batch.
struct SharedBatch {
  uint32_t id[kTileBlock];
  float2 mean[kTileBlock];
  float4 conic[kTileBlock];
  float depth[kTileBlock];

  // Thread `rank` loads list entry k.
  __device__ __forceinline__ void Load(const TileLists& l, int rank, uint32_t k) {
    const uint32_t g = l.ids[k];
    id[rank] = g;
    mean[rank] = l.mean2d[g];
    conic[rank] = l.conic_opacity[g];
    depth[rank] = l.depths[g];
  }
};

// The alpha pixel (fx, fy) composites a Gaussian with (mean, conic and
// opacity co), by the reference's rules, or 0 where it skips the Gaussian
// (power > 0, alpha < 1/255); dx, dy = mean - pixel. Every kernel that
// walks a tile list calls this one function, so the backward and the weight
// capture meet exactly the forward's alphas.
__device__ __forceinline__ float PixelAlpha(float2 mean, float4 co, float fx, float fy, float* dx, float* dy) {
  *dx = mean.x - fx;
  *dy = mean.y - fy;
  const float conic[3] = {co.x, co.y, co.z};
  const float power = GaussianPower(conic, *dx, *dy);
  if (power > 0.0f) return 0.0f;
  const float alpha = fminf(float(kMaxAlpha), co.w * GaussianExp<float>(power));
  return alpha < float(kMinAlpha) ? 0.0f : alpha;
}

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
