// Compositing stages of the CPU backend: buffer setup and the choice of the
// tile kernels' ISA (AVX2 when this build has it and the CPU supports it).
#define CARF_TILE_NAMESPACE baseline
#include <cstdlib>
#include <string_view>

#include "cpu/tile_kernels.h"
#include "cpu/tile_dispatch.h"

namespace carf::splat::cpu {

#if defined(CARF_SPLAT_HAVE_AVX2)
namespace avx2 {
template <typename T>
void ForwardAllTiles(const T* colors, const T* background, RasterContext<T>* ctx, RasterOutput<T>* out);
template <typename T>
void BackwardAllTiles(const T* colors, const T* background, const RasterOutputGrads<T>& og, RasterContext<T>* ctx);
template <typename T>
void BackwardChannelsAllTiles(const RasterOutputGrads<T>& og, RasterContext<T>* ctx);
template <typename T>
void CaptureWeightsAllTiles(int pass, const RasterContext<T>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                            float* weights);
}  // namespace avx2
#endif

namespace {

// Copies the compositing inputs of every binned Gaussian into rank order.
template <typename T>
void PackRecords(const T* colors, RasterContext<T>* ctx) {
  const size_t ranks = ctx->sorted_ids.size();
  const int C = ctx->channels;
  ctx->packed.resize(ranks * kPackStride);
  ctx->packed_colors.resize(ranks * C);
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(ranks), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t r = b; r < e; ++r) {
      // Gaussians come in depth order, i.e. scattered in memory: fetch ahead.
      if (r + 8 < e) {
        const size_t ahead = ctx->sorted_ids[r + 8];
        __builtin_prefetch(&ctx->mean2d[ahead * 2]);
        __builtin_prefetch(&ctx->conic_opacity[ahead * 4]);
        __builtin_prefetch(&ctx->footprints[ahead * 4]);
        __builtin_prefetch(&ctx->depths[ahead]);
        __builtin_prefetch(colors + ahead * C);
      }
      const size_t g = ctx->sorted_ids[r];
      T* P = ctx->packed.data() + r * kPackStride;
      P[baseline::kPackMean] = ctx->mean2d[g * 2];
      P[baseline::kPackMean + 1] = ctx->mean2d[g * 2 + 1];
      const T* co = &ctx->conic_opacity[g * 4];
      for (int i = 0; i < 3; ++i) P[baseline::kPackConic + i] = co[i];
      P[baseline::kPackOpacity] = co[3];
      P[baseline::kPackDepth] = ctx->depths[g];
      baseline::SpanShape(co, co[3], P + baseline::kPackShape);
      for (int i = 0; i < 4; ++i) P[baseline::kPackBox + i] = T(ctx->footprints[g * 4 + i]);
      P[baseline::kPackLnOpacity] = std::log(co[3]);
      for (int i = baseline::kPackLnOpacity + 1; i < kPackStride; ++i) P[i] = T(0);
      for (int c = 0; c < C; ++c) ctx->packed_colors[r * C + c] = colors[g * C + c];
    }
  }, 1024);
}

}  // namespace

// AVX2 + FMA when the CPU has both, unless CARF_SPLAT_NO_AVX2 is set (to
// anything but "0"): read at every call, so a test can run both kernels in
// one process (they agree to float rounding; docs/splat.md).
bool TileKernelsUseAvx2() {
#if defined(CARF_SPLAT_HAVE_AVX2)
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  const char* off = std::getenv("CARF_SPLAT_NO_AVX2");
  return has && !(off != nullptr && off[0] != '\0' && std::string_view(off) != "0");
#else
  return false;
#endif
}

template <typename T>
void RenderTilesCpu(const T* colors, const T* background, RasterContext<T>* ctx, RasterOutput<T>* out) {
  const int C = ctx->channels;
  const size_t plane = static_cast<size_t>(ctx->width) * ctx->height;
  out->width = ctx->width;
  out->height = ctx->height;
  out->channels = C;
  out->image.resize(plane * C);
  if (ctx->render_depth) {
    out->depth.resize(plane);
  } else {
    out->depth.clear();
  }
  out->alpha.resize(plane);
  ctx->final_transmittance.resize(plane);
  ctx->num_contrib.resize(plane);
  PackRecords(colors, ctx);
  ctx->tile_masks.resize(ctx->tile_lists.size());
  ctx->kernel_flags = g_factored_alpha.load(std::memory_order_relaxed) ? kKernelFactoredAlpha : 0;
  const T* packed_colors = ctx->packed_colors.data();
#if defined(CARF_SPLAT_HAVE_AVX2)
  if (TileKernelsUseAvx2()) return avx2::ForwardAllTiles(packed_colors, background, ctx, out);
#endif
  baseline::ForwardAllTiles(packed_colors, background, ctx, out);
}

template <typename T>
void RenderTilesBackwardCpu(const T* colors, const T* background, const RasterOutputGrads<T>& og,
                            RasterContext<T>* ctx) {
  (void)colors;  // the forward packed them in rank order
  const int slots = ThreadPool::Global().num_threads();
  // Each band clears its own buffer (in parallel) before accumulating.
  ctx->slot_grads.resize(ctx->sorted_ids.size() * static_cast<size_t>(kGColor + ctx->channels) * slots);
  const T* packed_colors = ctx->packed_colors.data();
#if defined(CARF_SPLAT_HAVE_AVX2)
  if (TileKernelsUseAvx2()) return avx2::BackwardAllTiles(packed_colors, background, og, ctx);
#endif
  baseline::BackwardAllTiles(packed_colors, background, og, ctx);
}

template <typename T>
void RenderTilesBackwardChannelsCpu(const RasterOutputGrads<T>& og, RasterContext<T>* ctx) {
  const int slots = ThreadPool::Global().num_threads();
  ctx->slot_grads.resize(ctx->sorted_ids.size() * static_cast<size_t>(ctx->channels) * slots);
#if defined(CARF_SPLAT_HAVE_AVX2)
  if (TileKernelsUseAvx2()) return avx2::BackwardChannelsAllTiles(og, ctx);
#endif
  baseline::BackwardChannelsAllTiles(og, ctx);
}

void CaptureWeightsCpu(int pass, const RasterContext<float>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                       float* weights) {
#if defined(CARF_SPLAT_HAVE_AVX2)
  if (TileKernelsUseAvx2()) return avx2::CaptureWeightsAllTiles(pass, ctx, counts_or_cursor, ids, weights);
#endif
  baseline::CaptureWeightsAllTiles(pass, ctx, counts_or_cursor, ids, weights);
}

template void RenderTilesBackwardChannelsCpu<float>(const RasterOutputGrads<float>&, RasterContext<float>*);
template void RenderTilesBackwardChannelsCpu<double>(const RasterOutputGrads<double>&, RasterContext<double>*);
template void RenderTilesCpu<float>(const float*, const float*, RasterContext<float>*, RasterOutput<float>*);
template void RenderTilesCpu<double>(const double*, const double*, RasterContext<double>*, RasterOutput<double>*);
template void RenderTilesBackwardCpu<float>(const float*, const float*, const RasterOutputGrads<float>&,
                                            RasterContext<float>*);
template void RenderTilesBackwardCpu<double>(const double*, const double*, const RasterOutputGrads<double>&,
                                             RasterContext<double>*);

}  // namespace carf::splat::cpu
