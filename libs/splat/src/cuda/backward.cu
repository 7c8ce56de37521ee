// Compositing backward on the device: the full one (geometry and channels)
// and the channel-only one for frozen geometry.
//
// Work mapping: as the forward, one block of 16 x 16 threads per tile and one
// thread per pixel, the tile's list loaded in batches of 256 into shared
// memory. The full backward walks the list back to front from the end, each
// thread joining at its pixel's last contributor and recovering T_i as
// T_{i+1} / (1 - alpha_i) (the reference's scheme); the channel-only backward
// replays the forward front to back up to the last contributor (the
// forward's own products, no division). Every thread of a warp handles the
// same Gaussian at the same time, so its per-pixel contributions are summed
// across the warp with shuffles first and one lane adds the warp's sum to the
// Gaussian's record with atomics (a warp with no contribution skips both).
//
// The full backward follows the CPU backend's formulation (cpu/tile_backward.h):
// one value per pixel, behind_i = T_final (bg . dL/dpix) + sum over the
// Gaussians j behind i of (c_j . dL/dpix) w_j, gives
// dL/dalpha_i = T_i (c_i . dL/dpix) - behind_i / (1 - alpha_i), with depth and
// alpha riding along as channels of value z_i and 1 (background 0).
#include "carf/splat/math/compositing.h"
#include "carf/splat/rasterizer.h"
#include "cuda/raster_state.h"
#include "cuda/tile_pixel.cuh"

namespace carf::splat::cuda {
namespace {

constexpr int kBlock = kTileBlock;
constexpr unsigned kFullMask = 0xFFFFFFFFu;

// v[0 .. n) summed over the warp into lane 0's v (other lanes keep partial
// sums). The CUDA emulation of the tests has this as one warp operation
// (each shuffle there is 32 context switches), the device a shuffle tree.
__device__ __forceinline__ void WarpSums(float* v, int n) {
#if defined(CARF_CUDA_EMULATION)
  ::carf::emu::WarpSumToLaneZero(v, n);
#else
  for (int q = 0; q < n; ++q)
    for (int offset = 16; offset > 0; offset /= 2) v[q] += __shfl_down_sync(kFullMask, v[q], offset);
#endif
}

struct BackwardArgs {
  TileLists l;
  int runtime_c;
  const float* colors;      // N x C
  const float* background;  // C
  const float* final_transmittance;
  const uint32_t* last_contributor;
  const float* dimage;  // C x H x W
  const float* ddepth;  // H x W or null
  const float* dalpha;  // H x W or null
  float* records;       // N x (kGColor + C) (full) or N x C (channel-only)
};

template <int kC>
__global__ void __launch_bounds__(kBlock) BackwardKernel(BackwardArgs a) {
  constexpr int kDp = kC > 0 ? kC : kMaxChannels;
  const int C = kC > 0 ? kC : a.runtime_c;
  const int record = kGColor + C;
  const TilePixel tp(a.l);
  const int rank = tp.rank, lane = tp.lane;
  const bool inside = tp.inside;
  const uint32_t begin = tp.begin, end = tp.end;
  const size_t plane = tp.plane, pix = tp.pix;

  __shared__ SharedBatch s;

  float dpix[kDp];
  float trans = 1.0f, behind = 0.0f, dp_depth = 0.0f, dp_alpha = 0.0f;
  uint32_t last = 0;
  if (inside) {
    trans = a.final_transmittance[pix];
    last = a.last_contributor[pix];
    for (int c = 0; c < C; ++c) {
      dpix[c] = a.dimage[c * plane + pix];
      behind += a.background[c] * dpix[c];
    }
    behind *= trans;
    if (a.ddepth) dp_depth = a.ddepth[pix];
    if (a.dalpha) dp_alpha = a.dalpha[pix];
  } else {
    for (int c = 0; c < C; ++c) dpix[c] = 0.0f;
  }
  const float fx = static_cast<float>(tp.px), fy = static_cast<float>(tp.py);
  // List positions walked back from the end; position p (0-based) is
  // composited by this pixel only when p < last.
  const uint32_t count_all = end - begin;
  for (uint32_t done_count = 0; done_count < count_all; done_count += kBlock) {
    const int count = min(static_cast<uint32_t>(kBlock), count_all - done_count);
    // Positions [lowest, lowest + count) come in this batch; it is skipped
    // when no pixel of the tile composited any of them (the tail of a
    // saturated tile's list). Also the barrier after the previous batch.
    const uint32_t lowest = count_all - done_count - count;
    if (__syncthreads_count(inside && last > lowest) == 0) continue;
    const uint32_t load = done_count + rank;
    if (load < count_all) s.Load(a.l, rank, end - 1 - load);
    __syncthreads();
    for (int j = 0; j < count; ++j) {
      const uint32_t position = count_all - 1 - (done_count + j);
      float dx = 0.0f, dy = 0.0f, alpha = 0.0f;
      if (inside && position < last) alpha = PixelAlpha(s.mean[j], s.conic[j], fx, fy, &dx, &dy);
      const bool contributes = alpha > 0.0f;
      if (!__any_sync(kFullMask, contributes)) continue;
      const uint32_t id = s.id[j];
      const float* col = a.colors + static_cast<size_t>(id) * C;
      // This pixel's share of the Gaussian's record (zeros where it does not
      // contribute), summed over the warp, then added by lane 0.
      float v[kGColor + kDp];
      for (int q = 0; q < kGColor + C; ++q) v[q] = 0.0f;
      if (contributes) {
        const float inv_one_minus = 1.0f / (1.0f - alpha);
        const float trans_i = trans * inv_one_minus;
        const float w = alpha * trans_i;
        float cdot = s.depth[j] * dp_depth + dp_alpha;
        for (int c = 0; c < C; ++c) cdot += col[c] * dpix[c];
        const float dl_da = trans_i * cdot - behind * inv_one_minus;
        behind += w * cdot;
        trans = trans_i;
        // No gradient through the 0.99 clamp.
        const float t = alpha < float(kMaxAlpha) ? alpha * dl_da : 0.0f;  // dL/dpower
        const float4 co = s.conic[j];
        v[kGMeanX] = -t * (co.x * dx + co.y * dy);
        v[kGMeanY] = -t * (co.z * dy + co.y * dx);
        v[kGConicA] = -0.5f * t * dx * dx;
        v[kGConicB] = -t * dx * dy;
        v[kGConicC] = -0.5f * t * dy * dy;
        v[kGOpacity] = t / co.w;
        v[kGDepth] = w * dp_depth;
        for (int c = 0; c < C; ++c) v[kGColor + c] = w * dpix[c];
      }
      WarpSums(v, kGColor + C);
      if (lane == 0) {
        float* rec = a.records + static_cast<size_t>(id) * record;
        for (int q = 0; q < kGColor + C; ++q) atomicAdd(rec + q, v[q]);
      }
    }
  }
}

template <int kC>
__global__ void __launch_bounds__(kBlock) BackwardChannelsKernel(BackwardArgs a) {
  constexpr int kDp = kC > 0 ? kC : kMaxChannels;
  const int C = kC > 0 ? kC : a.runtime_c;
  const TilePixel tp(a.l);
  const int rank = tp.rank, lane = tp.lane;
  const bool inside = tp.inside;
  const uint32_t begin = tp.begin, end = tp.end;
  const size_t plane = tp.plane, pix = tp.pix;

  __shared__ SharedBatch s;

  float dpix[kDp];
  const uint32_t last = inside ? a.last_contributor[pix] : 0;
  for (int c = 0; c < C; ++c) dpix[c] = inside ? a.dimage[c * plane + pix] : 0.0f;
  float trans = 1.0f;
  const float fx = static_cast<float>(tp.px), fy = static_cast<float>(tp.py);
  for (uint32_t batch = begin; batch < end; batch += kBlock) {
    // Leave when no pixel of the tile has contributors left.
    if (__syncthreads_count(batch - begin < last) == 0) break;
    const uint32_t k = batch + rank;
    if (k < end) s.Load(a.l, rank, k);
    __syncthreads();
    const int count = min(kBlock, static_cast<int>(end - batch));
    for (int j = 0; j < count; ++j) {
      const uint32_t position = batch - begin + j;
      float dx, dy, alpha = 0.0f;
      if (position < last) alpha = PixelAlpha(s.mean[j], s.conic[j], fx, fy, &dx, &dy);
      const bool contributes = alpha > 0.0f;
      if (!__any_sync(kFullMask, contributes)) continue;
      const float w = alpha * trans;
      if (contributes) trans *= 1.0f - alpha;
      float v[kDp];
      for (int c = 0; c < C; ++c) v[c] = w * dpix[c];
      WarpSums(v, C);
      if (lane == 0) {
        float* rec = a.records + static_cast<size_t>(s.id[j]) * C;
        for (int c = 0; c < C; ++c) atomicAdd(rec + c, v[c]);
      }
    }
  }
}

BackwardArgs MakeArgs(RasterState& s, float* records) {
  BackwardArgs a;
  a.l = ListsOf(s);
  a.runtime_c = s.channels;
  a.colors = s.channel_colors();
  a.background = s.background.data();
  a.final_transmittance = s.final_transmittance.data();
  a.last_contributor = s.last_contributor.data();
  a.dimage = s.dimage;
  a.ddepth = s.ddepth;
  a.dalpha = s.dalpha;
  a.records = records;
  return a;
}

}  // namespace

void RenderBackward(RasterState& s) {
  const int C = s.channels;
  s.records.Zero(s.n * static_cast<size_t>(kGColor + C));
  if (s.pixels() == 0 || s.n == 0) return;
  const BackwardArgs a = MakeArgs(s, s.records.data());
  const dim3 grid(s.tiles_x, s.tiles_y), block(kTileSize, kTileSize);
  ForChannelCount(C, [&](auto k) { CARF_LAUNCH(BackwardKernel<decltype(k)::value>, grid, block)(a); });
  CARF_CUDA_CHECK_LAUNCH("BackwardKernel");
}

void RenderBackwardChannels(RasterState& s) {
  const int C = s.channels;
  s.records.Zero(s.n * static_cast<size_t>(C));
  if (s.pixels() == 0 || s.n == 0) return;
  const BackwardArgs a = MakeArgs(s, s.records.data());
  const dim3 grid(s.tiles_x, s.tiles_y), block(kTileSize, kTileSize);
  ForChannelCount(C, [&](auto k) { CARF_LAUNCH(BackwardChannelsKernel<decltype(k)::value>, grid, block)(a); });
  CARF_CUDA_CHECK_LAUNCH("BackwardChannelsKernel");
}

}  // namespace carf::splat::cuda
