// Stages of the CPU backend (internal). Each stage reads and writes the
// RasterContext; see rasterizer.h for shapes.
//   PreprocessCpu          per Gaussian: project, cull, conic, radius, tile rect, SH colour
//   BinGaussiansCpu        depth sort of the visible Gaussians, then per-tile lists
//   RenderTilesCpu         per tile: front-to-back compositing of its list
//   RenderTilesBackwardCpu per tile: back-to-front gradients into per-slot buffers
//   PreprocessBackwardCpu  per Gaussian: reduce the slots, chain to the parameters
#pragma once

#include "carf/splat/rasterizer.h"

namespace carf::splat::cpu {

// Per-Gaussian gradient record of the compositing stage (slot_grads layout).
// Records are indexed by depth rank (RasterContext::sorted_ids).
enum GradSlot { kGMeanX = 0, kGMeanY, kGConicA, kGConicB, kGConicC, kGOpacity, kGDepth, kGColor };

// T values per rank in RasterContext::packed (layout in tile_kernels.h).
inline constexpr int kPackStride = 16;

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

template <typename T>
void PreprocessBackwardCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads);

}  // namespace carf::splat::cpu
