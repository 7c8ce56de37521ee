// Per-Gaussian backward of the projection. Work maps to threads as chunks of
// Gaussians; each reduces its own records over the slot buffers and writes
// only its own gradient entries: no hazards.
#include <algorithm>
#include <cmath>

#include "carf/core/thread_pool.h"
#include "carf/splat/math/sh.h"
#include "cpu/cpu_rasterizer.h"

namespace carf::splat::cpu {

template <typename T>
void PreprocessBackwardCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads) {
  const size_t n = in.num_gaussians;
  const int C = ctx->channels;
  const int record = kGColor + C;
  const int slots = ThreadPool::Global().num_threads();
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(record);
  const bool sh_mode = in.sh != nullptr;
  const int K = NumShCoeffs(in.sh_degree);
  // Every entry is written below (zeros for Gaussians that did not
  // contribute), in parallel: no serial clearing of the arrays first.
  grads->means.resize(n * 3);
  grads->means2d.resize(n * 2);
  grads->log_scales.resize(n * 3);
  grads->rotations.resize(n * 4);
  grads->logit_opacities.resize(n);
  const int channel_values = sh_mode ? K * 3 : C;
  T* channel_grads;
  if (sh_mode) {
    grads->sh.resize(n * K * 3);
    grads->features.clear();
    channel_grads = grads->sh.data();
  } else {
    grads->features.resize(n * C);
    grads->sh.clear();
    channel_grads = grads->features.data();
  }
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
      for (int j = 0; j < record; ++j) r[j] = T(0);
      for (int sl = 0; sl < slots; ++sl) {
        const T* src = ctx->slot_grads.data() + sl * slot_size + static_cast<size_t>(rank) * record;
        for (int j = 0; j < record; ++j) r[j] += src[j];
      }
      const T* p = in.means + i * 3;
      T dmean[3] = {T(0), T(0), T(0)};
      // Opacity.
      const T op = ctx->conic_opacity[i * 4 + 3];
      grads->logit_opacities[i] = r[kGOpacity] * op * (T(1) - op);
      // Channels.
      if (sh_mode) {
        T dir[3];
        const T dist = ViewDirection(p, view.center, dir);
        bool cl[3];
        for (int c = 0; c < 3; ++c) cl[c] = ctx->rgb_clamped[i * 3 + c] != 0;
        ShToRgbBackward(in.sh_degree, dir, dist, in.sh + i * K * 3, cl, &r[kGColor], &grads->sh[i * K * 3], dmean);
      } else {
        for (int c = 0; c < C; ++c) grads->features[i * C + c] = r[kGColor + c];
      }
      // Geometry: recompute the forward quantities.
      T tc[3], qn[4], R[9], s[3], Sigma[9], J[6], Tm[6], cov2[3];
      TransformToCamera(view, p, tc);
      const T qnorm = NormalizeQuaternion(in.rotations + i * 4, qn);
      RotationFromUnitQuaternion(qn, R);
      for (int a = 0; a < 3; ++a) s[a] = std::exp(in.log_scales[i * 3 + a]);
      Covariance3D(s, R, Sigma);
      bool clamped[2];
      EwaJacobian(view, tc, J, clamped);
      ProjectCovariance(view, J, Sigma, Tm, cov2);

      const T dmean2d[2] = {r[kGMeanX], r[kGMeanY]};
      grads->means2d[i * 2] = dmean2d[0];
      grads->means2d[i * 2 + 1] = dmean2d[1];
      T dt[3] = {T(0), T(0), r[kGDepth]};
      ProjectMeanBackward(view, tc, dmean2d, dt);
      const T dconic[3] = {r[kGConicA], r[kGConicB], r[kGConicC]};
      T dcov2[3], dSigma[9], dJ[6];
      ConicBackward(cov2, dconic, dcov2);
      ProjectCovarianceBackward(view, Tm, Sigma, dcov2, dSigma, dJ);
      EwaJacobianBackward(view, tc, clamped, dJ, dt);
      for (int j = 0; j < 3; ++j)
        dmean[j] += view.R[0 * 3 + j] * dt[0] + view.R[1 * 3 + j] * dt[1] + view.R[2 * 3 + j] * dt[2];
      for (int j = 0; j < 3; ++j) grads->means[i * 3 + j] = dmean[j];
      T ds[3], dR[9], dq[4];
      Covariance3DBackward(s, R, dSigma, ds, dR);
      for (int a = 0; a < 3; ++a) grads->log_scales[i * 3 + a] = ds[a] * s[a];
      RotationFromUnitQuaternionBackward(qn, dR, dq);
      NormalizeQuaternionBackward(qn, qnorm, dq, &grads->rotations[i * 4]);
    }
  }, 256);
}

template <typename T>
void PreprocessBackwardChannelsCpu(const RasterInputs<T>& in, RasterContext<T>* ctx, RasterGradients<T>* grads) {
  const size_t n = in.num_gaussians;
  const int C = ctx->channels;
  const int slots = ThreadPool::Global().num_threads();
  const size_t slot_size = ctx->sorted_ids.size() * static_cast<size_t>(C);
  const bool sh_mode = in.sh != nullptr;
  const int K = NumShCoeffs(in.sh_degree);
  grads->means.clear();
  grads->means2d.clear();
  grads->log_scales.clear();
  grads->rotations.clear();
  grads->logit_opacities.clear();
  const int channel_values = sh_mode ? K * 3 : C;
  T* channel_grads;
  if (sh_mode) {
    grads->sh.resize(n * K * 3);
    grads->features.clear();
    channel_grads = grads->sh.data();
  } else {
    grads->features.resize(n * C);
    grads->sh.clear();
    channel_grads = grads->features.data();
  }
  const PinholeView<T>& view = ctx->view;
  ThreadPool::Global().ParallelForChunks(0, static_cast<std::ptrdiff_t>(n), [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    T r[kMaxChannels];
    for (std::ptrdiff_t i = b; i < e; ++i) {
      const uint32_t rank = ctx->rank_of[i];
      if (ctx->radii[i] <= 0 || rank == UINT32_MAX) {
        std::fill_n(channel_grads + i * channel_values, channel_values, T(0));
        continue;
      }
      for (int c = 0; c < C; ++c) r[c] = T(0);
      for (int sl = 0; sl < slots; ++sl) {
        const T* src = ctx->slot_grads.data() + sl * slot_size + static_cast<size_t>(rank) * C;
        for (int c = 0; c < C; ++c) r[c] += src[c];
      }
      if (sh_mode) {
        T dir[3], dmean[3] = {T(0), T(0), T(0)};
        const T dist = ViewDirection(in.means + i * 3, view.center, dir);
        bool cl[3];
        for (int c = 0; c < 3; ++c) cl[c] = ctx->rgb_clamped[i * 3 + c] != 0;
        ShToRgbBackward(in.sh_degree, dir, dist, in.sh + i * K * 3, cl, r, &grads->sh[i * K * 3], dmean);
      } else {
        for (int c = 0; c < C; ++c) grads->features[i * C + c] = r[c];
      }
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
