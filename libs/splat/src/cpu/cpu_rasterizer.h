// Stages of the CPU backend (internal). Each stage reads and writes the
// RasterContext; see rasterizer.h for shapes.
//   PreprocessCpu          per Gaussian: project, cull, conic, radius, tile rect, SH colour
//   BinGaussiansCpu        depth sort of the visible Gaussians, then per-tile lists
//   RenderTilesCpu         per tile: front-to-back compositing of its list
//   RenderTilesBackwardCpu per tile: back-to-front gradients into per-slot buffers
//   PreprocessBackwardCpu  per Gaussian: reduce the slots, chain to the parameters
//   ...Channels variants   the same for the channel values only (frozen geometry)
#pragma once

#include <atomic>

#include "carf/splat/math/grad_record.h"
#include "carf/splat/rasterizer.h"

namespace carf::splat::cpu {

// The compositing stage's gradient records (slot_grads) follow
// math/grad_record.h, indexed by depth rank (RasterContext::sorted_ids).

// T values per rank in RasterContext::packed (layout in tile_common.h).
inline constexpr int kPackStride = 16;

// Whether the tile kernels may use the factored form of alpha (SegmentArg in
// tile_common.h). Always on in the toolkit; the tests turn it off to compare
// the two forms. Each forward records the setting in its context
// (kernel_flags), and its backward and replays follow the record.
inline std::atomic<bool> g_factored_alpha{true};
inline constexpr uint32_t kKernelFactoredAlpha = 1;

// Whether the tile kernels run their AVX2 build (the CPU has AVX2 and FMA, the build
// has the unit, and CARF_SPLAT_NO_AVX2 is unset or "0").
bool TileKernelsUseAvx2();

template <typename T>
PinholeView<T> MakeView(const RasterCamera& camera);

template <typename T>
void PreprocessCpu(const RasterInputs<T>& in, RasterContext<T>* ctx);

template <typename T>
void BinGaussiansCpu(RasterContext<T>* ctx);

// colors: N x C; background: C values.
template <typename T>
void RenderTilesCpu(const T* colors, const T* background, RasterContext<T>* ctx, RasterOutput<T>* out);

template <typename T>
void RenderTilesBackwardCpu(const T* colors, const T* background, const RasterOutputGrads<T>& grads,
                            RasterContext<T>* ctx);

// Channel-only variants (frozen geometry): slot records of C values per rank.
template <typename T>
void RenderTilesBackwardChannelsCpu(const RasterOutputGrads<T>& grads, RasterContext<T>* ctx);
template <typename T>
void PreprocessBackwardChannelsCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads);

// Capture of the compositing weights (weight_cache.h), pass 0 counts per
// pixel, pass 1 writes at per-pixel cursors.
void CaptureWeightsCpu(int pass, const RasterContext<float>* ctx, uint64_t* counts_or_cursor, uint32_t* ids,
                       float* weights);

template <typename T>
void PreprocessBackwardCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads);

}  // namespace carf::splat::cpu
