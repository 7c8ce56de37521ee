// Capture of the compositing weights on the device and their sparse products
// (device_weights.h).
//
// Work mapping: the capture replays the forward per tile (a 16 x 16 block,
// one thread per pixel, the tile list in shared-memory batches) twice: once
// counting each pixel's contributors, once writing them at the pixel's offset
// (an exclusive scan of the counts in between), so each thread writes only
// its own entries. A stable CUB radix sort of the entries by Gaussian then
// gives the Gaussian-major copy (entries of a Gaussian in pixel order). The
// render is one thread per pixel over its entries; the backward one thread
// per Gaussian over its entries of the Gaussian-major copy: a gather, no
// atomics, so its sums do not depend on scheduling.
#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>

#include <memory>

#include "carf/splat/device_weights.h"
#include "cuda/cuda_rasterizer.h"
#include "cuda/raster_state.h"
#include "cuda/tile_pixel.cuh"

namespace carf::splat {

struct DeviceCompositingWeights::Buffers {
  cuda::DeviceBuffer<uint64_t> counts, offsets;  // H W, H W + 1
  cuda::DeviceBuffer<uint32_t> ids;              // per entry: Gaussian
  cuda::DeviceBuffer<float> weights;             // per entry: alpha T
  cuda::DeviceBuffer<uint32_t> entry_pixel, entry_index, sorted_ids, sorted_entries;
  cuda::DeviceBuffer<uint32_t> g_pixel;          // Gaussian-major: pixel of each entry
  cuda::DeviceBuffer<float> g_weight;            // Gaussian-major: its weight
  cuda::DeviceBuffer<uint64_t> g_ranges;         // N x 2: [begin, end) into the Gaussian-major arrays
  cuda::DeviceBuffer<uint8_t> scratch;
};

namespace cuda {
namespace {

struct ReplayArgs {
  TileLists l;
  const uint32_t* last_contributor;
};

// Front to back over the pixel's contributors: visit(id, w = alpha T).
template <typename Visit>
__device__ void ReplayPixel(const ReplayArgs& a, Visit&& visit) {
  const TilePixel t(a.l);
  __shared__ SharedBatch s;
  const uint32_t last = t.inside ? a.last_contributor[t.pix] : 0;
  const float fx = static_cast<float>(t.px), fy = static_cast<float>(t.py);
  float trans = 1.0f;
  for (uint32_t batch = t.begin; batch < t.end; batch += kTileBlock) {
    if (__syncthreads_count(batch - t.begin < last) == 0) break;
    const uint32_t k = batch + t.rank;
    if (k < t.end) s.Load(a.l, t.rank, k);
    __syncthreads();
    const int count = min(kTileBlock, static_cast<int>(t.end - batch));
    for (int j = 0; j < count && batch - t.begin + j < last; ++j) {
      float dx, dy;
      const float alpha = PixelAlpha(s.mean[j], s.conic[j], fx, fy, &dx, &dy);  // the forward's alpha
      if (alpha == 0.0f) continue;
      visit(s.id[j], alpha * trans, t.pix);
      trans *= 1.0f - alpha;
    }
  }
}

__global__ void __launch_bounds__(kTileBlock) CountKernel(ReplayArgs a, uint64_t* counts) {
  uint64_t n = 0;
  ReplayPixel(a, [&](uint32_t, float, size_t) { ++n; });
  const TilePixel t(a.l);
  if (t.inside) counts[t.pix] = n;
}

__global__ void __launch_bounds__(kTileBlock) FillKernel(ReplayArgs a, const uint64_t* offsets, uint32_t* ids,
                                                         float* weights, uint32_t* entry_pixel,
                                                         uint32_t* entry_index) {
  const TilePixel t(a.l);
  uint64_t at = t.inside ? offsets[t.pix] : 0;
  ReplayPixel(a, [&](uint32_t id, float w, size_t p) {
    ids[at] = id;
    weights[at] = w;
    entry_pixel[at] = static_cast<uint32_t>(p);
    entry_index[at] = static_cast<uint32_t>(at);
    ++at;
  });
}

__global__ void GatherKernel(size_t entries, const uint32_t* sorted_entries, const uint32_t* entry_pixel,
                             const float* weights, uint32_t* g_pixel, float* g_weight) {
  const size_t j = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (j >= entries) return;
  const uint32_t e = sorted_entries[j];
  g_pixel[j] = entry_pixel[e];
  g_weight[j] = weights[e];
}

__global__ void GaussianRangesKernel(size_t entries, const uint32_t* sorted_ids, uint64_t* ranges) {
  const size_t j = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (j >= entries) return;
  const uint32_t id = sorted_ids[j];
  if (j == 0 || sorted_ids[j - 1] != id) ranges[2 * static_cast<size_t>(id)] = j;
  if (j == entries - 1 || sorted_ids[j + 1] != id) ranges[2 * static_cast<size_t>(id) + 1] = j + 1;
}

__global__ void RenderKernel(size_t pixels, int C, const uint64_t* offsets, const uint32_t* ids,
                             const float* weights, const float* values, float* image) {
  const size_t p = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (p >= pixels) return;
  float acc[kMaxChannels];
  for (int c = 0; c < C; ++c) acc[c] = 0.0f;
  for (uint64_t j = offsets[p]; j < offsets[p + 1]; ++j) {
    const float w = weights[j];
    const float* v = values + static_cast<size_t>(ids[j]) * C;
    for (int c = 0; c < C; ++c) acc[c] += w * v[c];
  }
  for (int c = 0; c < C; ++c) image[c * pixels + p] = acc[c];
}

__global__ void BackwardKernel(size_t n, size_t pixels, int C, const uint64_t* ranges, const uint32_t* g_pixel,
                               const float* g_weight, const float* dimage, float* dvalues) {
  const size_t i = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (i >= n) return;
  float acc[kMaxChannels];
  for (int c = 0; c < C; ++c) acc[c] = 0.0f;
  for (uint64_t j = ranges[2 * i]; j < ranges[2 * i + 1]; ++j) {
    const float w = g_weight[j];
    const uint32_t p = g_pixel[j];
    for (int c = 0; c < C; ++c) acc[c] += w * dimage[c * pixels + p];
  }
  for (int c = 0; c < C; ++c) dvalues[i * C + c] = acc[c];
}

}  // namespace

void CaptureWeightsCuda(const RasterContext<float>& ctx, DeviceCompositingWeights* w) {
  const RasterState& s = *ctx.device_state;
  if (!w->buffers) w->buffers = std::make_shared<DeviceCompositingWeights::Buffers>();
  auto& b = *w->buffers;
  const size_t pixels = s.pixels();
  w->width = s.width;
  w->height = s.height;
  w->num_gaussians = s.n;
  const ReplayArgs a{ListsOf(s), s.last_contributor.data()};
  const dim3 grid(s.tiles_x, s.tiles_y), block(kTileSize, kTileSize);
  b.counts.Zero(pixels + 1);
  CARF_LAUNCH(CountKernel, grid, block)(a, b.counts.data());
  CARF_CUDA_CHECK_LAUNCH("CountKernel");
  b.offsets.Reserve(pixels + 1);
  size_t bytes = 0;
  CARF_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, bytes, b.counts.data(), b.offsets.data(), pixels + 1));
  CARF_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(b.scratch.Reserve(bytes), bytes, b.counts.data(), b.offsets.data(),
                                                pixels + 1));
  uint64_t entries = 0;
  CARF_CUDA_CHECK(cudaMemcpy(&entries, b.offsets.data() + pixels, sizeof(entries), cudaMemcpyDeviceToHost));
  if (entries >= (uint64_t(1) << 32))
    carf::cuda::ThrowCudaOutOfMemory(entries * 24, "more than 2^32 (pixel, Gaussian) pairs in one view");
  w->num_entries = entries;
  b.ids.Reserve(entries);
  b.weights.Reserve(entries);
  b.entry_pixel.Reserve(entries);
  b.entry_index.Reserve(entries);
  b.g_ranges.Zero(2 * s.n);  // Gaussians without entries: [0, 0)
  if (entries == 0) return;
  CARF_LAUNCH(FillKernel, grid, block)(a, b.offsets.data(), b.ids.data(), b.weights.data(), b.entry_pixel.data(),
                              b.entry_index.data());
  CARF_CUDA_CHECK_LAUNCH("FillKernel");
  b.sorted_ids.Reserve(entries);
  b.sorted_entries.Reserve(entries);
  int end_bit = 1;
  while (end_bit < 32 && (uint64_t(1) << end_bit) < s.n) ++end_bit;
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, bytes, b.ids.data(), b.sorted_ids.data(),
                                                  b.entry_index.data(), b.sorted_entries.data(), entries, 0, end_bit));
  CARF_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(b.scratch.Reserve(bytes), bytes, b.ids.data(), b.sorted_ids.data(),
                                                  b.entry_index.data(), b.sorted_entries.data(), entries, 0, end_bit));
  b.g_pixel.Reserve(entries);
  b.g_weight.Reserve(entries);
  CARF_LAUNCH(GatherKernel, BlocksFor(entries), 256)(entries, b.sorted_entries.data(), b.entry_pixel.data(), b.weights.data(),
                                            b.g_pixel.data(), b.g_weight.data());
  CARF_CUDA_CHECK_LAUNCH("GatherKernel");
  CARF_LAUNCH(GaussianRangesKernel, BlocksFor(entries), 256)(entries, b.sorted_ids.data(), b.g_ranges.data());
  CARF_CUDA_CHECK_LAUNCH("GaussianRangesKernel");
  // Kept: the pixel-major pairs and the Gaussian-major copy, 16 bytes per
  // pair; the capture's own buffers go.
  for (auto* buffer : {&b.entry_pixel, &b.entry_index, &b.sorted_ids, &b.sorted_entries}) buffer->Release();
  b.counts.Release();
  b.scratch.Release();
}

void RenderWeightsCuda(const DeviceCompositingWeights& w, const float* values, int C, float* image) {
  const size_t pixels = static_cast<size_t>(w.width) * w.height;
  if (pixels == 0) return;
  const auto& b = *w.buffers;
  CARF_LAUNCH(RenderKernel, BlocksFor(pixels), 256)(pixels, C, b.offsets.data(), b.ids.data(), b.weights.data(), values,
                                           image);
  CARF_CUDA_CHECK_LAUNCH("RenderKernel");
}

void RenderWeightsBackwardCuda(const DeviceCompositingWeights& w, const float* dimage, int C, float* dvalues) {
  if (w.num_gaussians == 0) return;
  const auto& b = *w.buffers;
  const size_t pixels = static_cast<size_t>(w.width) * w.height;
  CARF_LAUNCH(BackwardKernel, BlocksFor(w.num_gaussians), 256)(w.num_gaussians, pixels, C, b.g_ranges.data(),
                                                      b.g_pixel.data(), b.g_weight.data(), dimage, dvalues);
  CARF_CUDA_CHECK_LAUNCH("BackwardKernel");
}

size_t WeightsBytesCuda(const DeviceCompositingWeights& w) {
  if (!w.buffers) return 0;
  const auto& b = *w.buffers;
  return b.counts.bytes() + b.offsets.bytes() + b.ids.bytes() + b.weights.bytes() + b.entry_pixel.bytes() +
         b.entry_index.bytes() + b.sorted_ids.bytes() + b.sorted_entries.bytes() + b.g_pixel.bytes() +
         b.g_weight.bytes() + b.g_ranges.bytes() + b.scratch.bytes();
}

void WeightsToHostCuda(const DeviceCompositingWeights& w, CompositingWeights* host) {
  const size_t pixels = static_cast<size_t>(w.width) * w.height;
  host->width = w.width;
  host->height = w.height;
  host->num_gaussians = w.num_gaussians;
  host->offsets.resize(pixels + 1);
  host->ids.resize(w.num_entries);
  host->weights.resize(w.num_entries);
  const auto& b = *w.buffers;
  b.offsets.Download(host->offsets.data(), pixels + 1);
  b.ids.Download(host->ids.data(), w.num_entries);
  b.weights.Download(host->weights.data(), w.num_entries);
}

}  // namespace cuda
}  // namespace carf::splat
