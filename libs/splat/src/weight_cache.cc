// Capture and sparse products of the compositing weights (weight_cache.h).
#include "carf/splat/weight_cache.h"

#include <algorithm>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat {
namespace {

void CheckChannels(int channels) {
  if (channels < 1 || channels > kMaxChannels)
    ThrowInput("compositing weights: {} channels; 1..{} are supported", channels, kMaxChannels);
}

template <int kC>
void RenderRows(const CompositingWeights& w, const float* values, int runtime_c, float* image, std::ptrdiff_t b,
                std::ptrdiff_t e) {
  const int C = kC > 0 ? kC : runtime_c;
  const size_t plane = static_cast<size_t>(w.width) * w.height;
  float acc[kMaxChannels];
  for (std::ptrdiff_t p = b; p < e; ++p) {
    for (int c = 0; c < C; ++c) acc[c] = 0.0f;
    for (uint64_t j = w.offsets[p], end = w.offsets[p + 1]; j < end; ++j) {
      const float wt = w.weights[j];
      const float* v = values + static_cast<size_t>(w.ids[j]) * C;
      for (int c = 0; c < C; ++c) acc[c] += wt * v[c];
    }
    for (int c = 0; c < C; ++c) image[c * plane + p] = acc[c];
  }
}

template <int kC>
void BackwardRows(const CompositingWeights& w, const float* dimage, int runtime_c, float* buf, std::ptrdiff_t b,
                  std::ptrdiff_t e) {
  const int C = kC > 0 ? kC : runtime_c;
  const size_t plane = static_cast<size_t>(w.width) * w.height;
  float g[kMaxChannels];
  for (std::ptrdiff_t p = b; p < e; ++p) {
    bool any = false;
    for (int c = 0; c < C; ++c) {
      g[c] = dimage[c * plane + p];
      any |= g[c] != 0.0f;
    }
    if (!any) continue;
    for (uint64_t j = w.offsets[p], end = w.offsets[p + 1]; j < end; ++j) {
      const float wt = w.weights[j];
      float* d = buf + static_cast<size_t>(w.ids[j]) * C;
      for (int c = 0; c < C; ++c) d[c] += wt * g[c];
    }
  }
}

}  // namespace

void CaptureCompositingWeights(const RasterContext<float>& ctx, CompositingWeights* w) {
  CARF_ASSERT(w != nullptr);
  if (ctx.forward_device != RasterDevice::kCpu)
    ThrowInput("compositing weights: captured from CPU forward passes only; render the view with --device cpu");
  const size_t pixels = static_cast<size_t>(ctx.width) * ctx.height;
  if (pixels == 0 || ctx.num_contrib.size() != pixels || ctx.tile_masks.size() != ctx.tile_lists.size())
    throw InternalError("compositing weights: the context holds no forward pass");
  w->width = ctx.width;
  w->height = ctx.height;
  w->num_gaussians = ctx.num_gaussians;
  w->offsets.assign(pixels + 1, 0);
  cpu::CaptureWeightsCpu(0, &ctx, w->offsets.data() + 1, nullptr, nullptr);
  for (size_t p = 0; p < pixels; ++p) w->offsets[p + 1] += w->offsets[p];
  w->ids.resize(w->offsets[pixels]);
  w->weights.resize(w->offsets[pixels]);
  std::vector<uint64_t> cursor(w->offsets.begin(), w->offsets.end() - 1);
  cpu::CaptureWeightsCpu(1, &ctx, cursor.data(), w->ids.data(), w->weights.data());
}

void RenderWithWeights(const CompositingWeights& w, const float* values, int channels, std::vector<float>* image) {
  CARF_ASSERT(image != nullptr);
  CheckChannels(channels);
  const std::ptrdiff_t pixels = static_cast<std::ptrdiff_t>(w.width) * w.height;
  image->resize(static_cast<size_t>(pixels) * channels);
  float* out = image->data();
  ThreadPool::Global().ParallelForChunks(0, pixels, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    switch (channels) {
      case 1: RenderRows<1>(w, values, 1, out, b, e); break;
      case 3: RenderRows<3>(w, values, 3, out, b, e); break;
      default: RenderRows<0>(w, values, channels, out, b, e); break;
    }
  }, 4096);
}

void RenderWithWeightsBackward(const CompositingWeights& w, const float* dimage, int channels,
                               std::vector<float>* dvalues, WeightsBackwardScratch* scratch) {
  CARF_ASSERT(dvalues != nullptr && scratch != nullptr);
  CheckChannels(channels);
  const std::ptrdiff_t pixels = static_cast<std::ptrdiff_t>(w.width) * w.height;
  const size_t n = w.num_gaussians * static_cast<size_t>(channels);
  const int bands = ThreadPool::Global().num_threads();
  scratch->bands.resize(n * bands);
  ThreadPool::Global().ParallelFor(0, bands, [&](std::ptrdiff_t band) {
    float* buf = scratch->bands.data() + n * band;
    std::fill_n(buf, n, 0.0f);
    const std::ptrdiff_t b = pixels * band / bands, e = pixels * (band + 1) / bands;
    switch (channels) {
      case 1: BackwardRows<1>(w, dimage, 1, buf, b, e); break;
      case 3: BackwardRows<3>(w, dimage, 3, buf, b, e); break;
      default: BackwardRows<0>(w, dimage, channels, buf, b, e); break;
    }
  });
  dvalues->resize(n);
  float* out = dvalues->data();
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t i = b; i < e; ++i) {
      float s = 0.0f;
      for (int band = 0; band < bands; ++band) s += scratch->bands[n * band + i];
      out[i] = s;
    }
  }, 1 << 14);
}

}  // namespace carf::splat
