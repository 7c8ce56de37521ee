// Per-Gaussian backward of the projection (math/gaussian_preprocess.h). Work maps to threads as chunks of
// Gaussians; each reduces its own records over the slot buffers and writes
// only its own gradient entries: no hazards.
#include <algorithm>
#include <cmath>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/gaussian_preprocess.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat::cpu {
namespace {

// The channel-value gradient array for these inputs (grads->sh for SH
// inputs, grads->features otherwise; resized, the other one cleared) and the
// number of values per Gaussian.
template <typename T>
T* ChannelGradients(const RasterInputs<T>& in, int C, RasterGradients<T>* grads, int* per_gaussian) {
  const size_t n = in.num_gaussians;
  if (in.sh) {
    *per_gaussian = NumShCoeffs(in.sh_degree) * 3;
    grads->sh.resize(n * *per_gaussian);
    grads->features.clear();
    return grads->sh.data();
  }
  *per_gaussian = C;
  grads->features.resize(n * C);
  grads->sh.clear();
  return grads->features.data();
}

// Sum over the slot buffers of one rank's gradient record.
template <typename T>
void ReduceSlots(const RasterContext<T>& ctx, uint32_t rank, int record, size_t slot_size, int slots, T* r) {
  for (int j = 0; j < record; ++j) r[j] = T(0);
  for (int sl = 0; sl < slots; ++sl) {
    const T* src = ctx.slot_grads.data() + sl * slot_size + static_cast<size_t>(rank) * record;
    for (int j = 0; j < record; ++j) r[j] += src[j];
  }
}

// Gaussian i's channel-value gradients from dL/d(its channel values): through
// the SH evaluation (adding the view direction's share to dmean) or copied.
template <typename T>
void ChannelBackward(const RasterInputs<T>& in, const RasterContext<T>& ctx, size_t i, const T* dcolor,
                     T* channel_grads, int per_gaussian, T dmean[3]) {
  if (in.sh) {
    bool cl[3];
    for (int c = 0; c < 3; ++c) cl[c] = ctx.rgb_clamped[i * 3 + c] != 0;
    GaussianColorBackward(ctx.view, in.sh_degree, in.means + i * 3, in.sh + i * per_gaussian, cl, dcolor,
                          channel_grads + i * per_gaussian, dmean);
  } else {
    std::copy_n(dcolor, per_gaussian, channel_grads + i * per_gaussian);
  }
}

}  // namespace

template <typename T>
void PreprocessBackwardCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads) {
  const size_t n = in.num_gaussians;
  const int C = ctx->channels;
  const int record = kGColor + C;
  const int slots = ThreadPool::Global().num_threads();
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(record);
  // Every entry is written below (zeros for Gaussians that did not
  // contribute), in parallel: no serial clearing of the arrays first.
  grads->means.resize(n * 3);
  grads->means2d.resize(n * 2);
  grads->log_scales.resize(n * 3);
  grads->rotations.resize(n * 4);
  grads->logit_opacities.resize(n);
  int channel_values = 0;
  T* channel_grads = ChannelGradients(in, C, grads, &channel_values);
  const PinholeView<T>& view = ctx->view;
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    T r[kGColor + kMaxChannels];
    for (std::ptrdiff_t i = b; i < e; ++i) {
      // The slot records are in rank order, i.e. scattered in Gaussian order:
      // fetch those of a later Gaussian while this one computes.
      constexpr std::ptrdiff_t kAhead = 8;
      if (i + kAhead < e) {
        const uint32_t ahead = ctx->rank_of[i + kAhead];
        if (ahead != UINT32_MAX) {
          for (int sl = 0; sl < slots; ++sl)
            __builtin_prefetch(ctx->slot_grads.data() + sl * slot_size + static_cast<size_t>(ahead) * record);
        }
      }
      // Gaussians that were not binned (culled, or opacity below 1/255) never contributed.
      const uint32_t rank = ctx->rank_of[i];
      if (ctx->radii[i] <= 0 || rank == UINT32_MAX) {
        std::fill_n(&grads->means[i * 3], 3, T(0));
        std::fill_n(&grads->means2d[i * 2], 2, T(0));
        std::fill_n(&grads->log_scales[i * 3], 3, T(0));
        std::fill_n(&grads->rotations[i * 4], 4, T(0));
        grads->logit_opacities[i] = T(0);
        std::fill_n(channel_grads + i * channel_values, channel_values, T(0));
        continue;
      }
      ReduceSlots(*ctx, rank, record, slot_size, slots, r);
      T dmean[3] = {T(0), T(0), T(0)};
      ChannelBackward(in, *ctx, i, &r[kGColor], channel_grads, channel_values, dmean);
      const ProjectedGradient<T> pg = {{r[kGMeanX], r[kGMeanY]},
                                       {r[kGConicA], r[kGConicB], r[kGConicC]},
                                       r[kGOpacity],
                                       r[kGDepth]};
      grads->means2d[i * 2] = pg.mean2d[0];
      grads->means2d[i * 2 + 1] = pg.mean2d[1];
      ProjectGaussianBackward(view, in.means + i * 3, in.log_scales + i * 3, in.rotations + i * 4,
                              ctx->conic_opacity[i * 4 + 3], pg, dmean, &grads->log_scales[i * 3],
                              &grads->rotations[i * 4], &grads->logit_opacities[i]);
      for (int j = 0; j < 3; ++j) grads->means[i * 3 + j] = dmean[j];
    }
  }, 256);
}

template <typename T>
void PreprocessBackwardChannelsCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads) {
  const size_t n = in.num_gaussians;
  const int C = ctx->channels;
  const int slots = ThreadPool::Global().num_threads();
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(C);
  grads->means.clear();
  grads->means2d.clear();
  grads->log_scales.clear();
  grads->rotations.clear();
  grads->logit_opacities.clear();
  int channel_values = 0;
  T* channel_grads = ChannelGradients(in, C, grads, &channel_values);
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    T r[kMaxChannels];
    for (std::ptrdiff_t i = b; i < e; ++i) {
      const uint32_t rank = ctx->rank_of[i];
      if (ctx->radii[i] <= 0 || rank == UINT32_MAX) {
        std::fill_n(channel_grads + i * channel_values, channel_values, T(0));
        continue;
      }
      ReduceSlots(*ctx, rank, C, slot_size, slots, r);
      T dmean[3] = {T(0), T(0), T(0)};  // the geometry is frozen: unused
      ChannelBackward(in, *ctx, i, r, channel_grads, channel_values, dmean);
    }
  }, 1024);
}

template void PreprocessBackwardChannelsCpu<float>(const RasterInputs<float>&, RasterContext<float>*,
                                                   RasterGradients<float>*);
template void PreprocessBackwardChannelsCpu<double>(const RasterInputs<double>&, RasterContext<double>*,
                                                    RasterGradients<double>*);
template void PreprocessBackwardCpu<float>(const RasterInputs<float>&, RasterContext<float>*, RasterGradients<float>*);
template void PreprocessBackwardCpu<double>(const RasterInputs<double>&, RasterContext<double>*,
                                            RasterGradients<double>*);

}  // namespace carf::splat::cpu
