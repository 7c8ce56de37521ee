// Front-to-back compositing on the device.
//
// Work mapping: one block of 16 x 16 threads per tile, one thread per pixel.
// The tile's list (depth order) is walked in batches of 256 Gaussians that the
// block's threads load together into shared memory; each thread then
// composites the batch for its pixel, with the reference's rules
// (math/compositing.h: the power guard, alpha = min(0.99, opacity exp),
// skip below 1/255, stop before T would fall under 1e-4). A thread that has
// stopped only helps load; the block leaves when all have stopped. Per pixel
// it keeps the final transmittance and how far into the list its last
// contributor was, for the backward.
#include "carf/splat/math/compositing.h"
#include "carf/splat/rasterizer.h"
#include "cuda/raster_state.h"
#include "cuda/tile_pixel.cuh"

namespace carf::splat::cuda {
namespace {

constexpr int kBlock = kTileBlock;

struct ForwardArgs {
  TileLists l;
  int runtime_c;
  bool render_depth;
  const float* colors;  // N x C
  const float* background;
  float* image;
  float* depth;
  float* alpha;
  float* final_transmittance;
  uint32_t* last_contributor;
};

// kC > 0: that many channels, held in registers; 0: runtime_c (<= 32).
template <int kC>
__global__ void __launch_bounds__(kBlock) ForwardKernel(ForwardArgs a) {
  constexpr int kAcc = kC > 0 ? kC : kMaxChannels;
  const int C = kC > 0 ? kC : a.runtime_c;
  const TilePixel t(a.l);
  const int rank = t.rank;
  const uint32_t begin = t.begin, end = t.end;

  __shared__ SharedBatch s;

  bool done = !t.inside;
  float trans = 1.0f, acc_depth = 0.0f;
  float acc[kAcc];
  for (int c = 0; c < kAcc; ++c) acc[c] = 0.0f;
  uint32_t walked = 0, last = 0;
  const float fx = static_cast<float>(t.px), fy = static_cast<float>(t.py);
  for (uint32_t batch = begin; batch < end; batch += kBlock) {
    if (__syncthreads_count(done) == kBlock) break;
    const uint32_t k = batch + rank;
    if (k < end) s.Load(a.l, rank, k);
    __syncthreads();
    const int count = min(kBlock, static_cast<int>(end - batch));
    for (int j = 0; !done && j < count; ++j) {
      ++walked;
      float dx, dy;
      const float alpha = PixelAlpha(s.mean[j], s.conic[j], fx, fy, &dx, &dy);
      if (alpha == 0.0f) continue;
      const float next = trans * (1.0f - alpha);
      if (next < float(kMinTransmittance)) {
        done = true;
        continue;
      }
      const float* col = a.colors + static_cast<size_t>(s.id[j]) * C;
      for (int c = 0; c < C; ++c) acc[c] += col[c] * alpha * trans;
      acc_depth += s.depth[j] * alpha * trans;
      trans = next;
      last = walked;
    }
  }
  if (!t.inside) return;
  const size_t plane = t.plane, pix = t.pix;
  for (int c = 0; c < C; ++c) a.image[c * plane + pix] = acc[c] + trans * a.background[c];
  if (a.render_depth) a.depth[pix] = acc_depth;
  a.alpha[pix] = 1.0f - trans;
  a.final_transmittance[pix] = trans;
  a.last_contributor[pix] = last;
}

}  // namespace

void RenderForward(RasterState& s) {
  const size_t plane = s.pixels();
  const int C = s.channels;
  ForwardArgs a;
  a.l = ListsOf(s);
  a.runtime_c = C;
  a.render_depth = s.render_depth;
  a.colors = s.channel_colors();
  a.background = s.background.data();
  a.image = s.image.Reserve(plane * C);
  a.depth = s.depth.Reserve(s.render_depth ? plane : 1);
  a.alpha = s.alpha.Reserve(plane);
  a.final_transmittance = s.final_transmittance.Reserve(plane);
  a.last_contributor = s.last_contributor.Reserve(plane);
  if (plane == 0) return;
  const dim3 grid(s.tiles_x, s.tiles_y), block(kTileSize, kTileSize);
  ForChannelCount(C, [&](auto k) { CARF_LAUNCH(ForwardKernel<decltype(k)::value>, grid, block)(a); });
  CARF_CUDA_CHECK_LAUNCH("ForwardKernel");
}

}  // namespace carf::splat::cuda
