// The photometric loss (1 - lambda) L1 + lambda (1 - SSIM) and its gradient
// on the device, with the CPU's definition (image_loss.cc): an 11 x 11
// Gaussian window (sigma 1.5), zero-padded "same" blurs per channel, C1 =
// 0.01^2, C2 = 0.03^2, the mean over every pixel and channel.
//
// Work mapping: four passes, one thread per (channel, pixel) each, in blocks
// of 256: (1) the horizontal blur of the four moments a, b, a^2 + b^2, ab
// (formed on the fly); (2) their vertical blur, the SSIM map and its partials
// with respect to mu_a, E[a^2] and E[ab] (the map summed per block, then one
// double atomic per block); (3) the horizontal blur of the three partials
// (the blur is its own adjoint); (4) their vertical blur, combined with a and
// b into dSSIM/da and with L1's sign into the gradient (|d| and d^2 summed as
// in 2). The taps are paired around the centre in the CPU's order.
#include <cub/block/block_reduce.cuh>

#include <cmath>

#include "carf/core/cuda_memory.h"
#include "cuda/device_kernels.h"

namespace carf::gs_train::cuda {

using carf::cuda::BlocksFor;
using carf::cuda::DeviceBuffer;

struct LossScratch {
  DeviceBuffer<float> blurred;   // C x 4 planes (pass 1), then C x 3 (pass 3)
  DeviceBuffer<float> adjoints;  // C x 3 planes
  DeviceBuffer<double> sums;     // SSIM map, |d|, d^2
};

LossScratch* NewLossScratch() { return new LossScratch(); }
void DeleteLossScratch(LossScratch* scratch) { delete scratch; }

namespace {

constexpr int kWindow = 11, kRadius = 5, kThreads = 256;
constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;

struct Window {
  float g[kWindow];
};

// The window of image_loss.cc (normalised in double, then rounded).
Window MakeWindow() {
  double w[kWindow], sum = 0;
  for (int i = 0; i < kWindow; ++i) {
    const double d = i - kRadius;
    w[i] = std::exp(-d * d / (2 * 1.5 * 1.5));
    sum += w[i];
  }
  Window out;
  for (int i = 0; i < kWindow; ++i) out.g[i] = static_cast<float>(w[i] / sum);
  return out;
}

// g5 p5 + g0 (p0 + p10) + ... + g4 (p4 + p6), p_k = value at offset k - 5
// along the axis (zero outside [0, size)).
template <typename F>
__device__ __forceinline__ float Blur1D(const Window& w, int at, int size, F&& value) {
  auto v = [&](int k) {
    const int i = at + k - kRadius;
    return i >= 0 && i < size ? value(i) : 0.0f;
  };
  float acc = w.g[5] * v(5);
  acc += w.g[0] * (v(0) + v(10));
  acc += w.g[1] * (v(1) + v(9));
  acc += w.g[2] * (v(2) + v(8));
  acc += w.g[3] * (v(3) + v(7));
  acc += w.g[4] * (v(4) + v(6));
  return acc;
}

__global__ void HorizontalMomentsKernel(Window w, int C, int H, int W, const float* __restrict__ a,
                                        const float* __restrict__ b, float* __restrict__ out) {
  const size_t plane = static_cast<size_t>(H) * W;
  const size_t t = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (t >= plane * C) return;
  const int c = static_cast<int>(t / plane);
  const size_t pix = t % plane;
  const int y = static_cast<int>(pix / W), x = static_cast<int>(pix % W);
  const float* ra = a + c * plane + static_cast<size_t>(y) * W;
  const float* rb = b + c * plane + static_cast<size_t>(y) * W;
  float* o = out + static_cast<size_t>(c) * 4 * plane + pix;
  o[0] = Blur1D(w, x, W, [&](int i) { return ra[i]; });
  o[plane] = Blur1D(w, x, W, [&](int i) { return rb[i]; });
  o[2 * plane] = Blur1D(w, x, W, [&](int i) { return ra[i] * ra[i] + rb[i] * rb[i]; });
  o[3 * plane] = Blur1D(w, x, W, [&](int i) { return ra[i] * rb[i]; });
}

__global__ void VerticalSsimKernel(Window w, int C, int H, int W, float inv_n, const float* __restrict__ hb,
                                   float* __restrict__ adj, double* __restrict__ sums) {
  using Reduce = cub::BlockReduce<double, kThreads>;
  __shared__ typename Reduce::TempStorage storage;
  const size_t plane = static_cast<size_t>(H) * W;
  const size_t t = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  double map_value = 0.0;
  if (t < plane * C) {
    const int c = static_cast<int>(t / plane);
    const size_t pix = t % plane;
    const int y = static_cast<int>(pix / W), x = static_cast<int>(pix % W);
    const float* base = hb + static_cast<size_t>(c) * 4 * plane + x;
    float m[4];
    for (int k = 0; k < 4; ++k) {
      const float* col = base + k * plane;
      m[k] = Blur1D(w, y, H, [&](int i) { return col[static_cast<size_t>(i) * W]; });
    }
    const float ma = m[0], mb = m[1];
    const float m2 = ma * ma + mb * mb;
    const float s_ab = m[3] - ma * mb;
    const float a1 = 2 * ma * mb + float(kC1), a2 = 2 * s_ab + float(kC2);
    const float b1 = m2 + float(kC1), b2 = (m[2] - m2) + float(kC2);
    const float r = 1.0f / (b1 * b2);
    const float map = (a1 * a2) * r;
    map_value = map;
    float* o = adj + static_cast<size_t>(c) * 3 * plane + pix;
    o[0] = inv_n * ((2 * mb * a2 - 2 * mb * a1) * r - map * (2 * ma * (b2 * r) - 2 * ma * (b1 * r)));
    o[plane] = inv_n * (-map * (b1 * r));
    o[2 * plane] = inv_n * (2 * a1 * r);
  }
  const double total = Reduce(storage).Sum(map_value);
  if (threadIdx.x == 0) atomicAdd(sums, total);
}

__global__ void HorizontalAdjointsKernel(Window w, int C, int H, int W, const float* __restrict__ adj,
                                         float* __restrict__ out) {
  const size_t plane = static_cast<size_t>(H) * W;
  const size_t t = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  if (t >= plane * C) return;
  const int c = static_cast<int>(t / plane);
  const size_t pix = t % plane;
  const int y = static_cast<int>(pix / W), x = static_cast<int>(pix % W);
  for (int k = 0; k < 3; ++k) {
    const float* row = adj + (static_cast<size_t>(c) * 3 + k) * plane + static_cast<size_t>(y) * W;
    out[(static_cast<size_t>(c) * 3 + k) * plane + pix] = Blur1D(w, x, W, [&](int i) { return row[i]; });
  }
}

__global__ void VerticalCombineKernel(Window w, int C, int H, int W, float inv_n, float wl1, float wssim,
                                      const float* __restrict__ a, const float* __restrict__ b,
                                      const float* __restrict__ hb, float* __restrict__ grad,
                                      double* __restrict__ sums) {
  using Reduce = cub::BlockReduce<double, kThreads>;
  __shared__ typename Reduce::TempStorage storage;
  const size_t plane = static_cast<size_t>(H) * W;
  const size_t t = blockIdx.x * static_cast<size_t>(blockDim.x) + threadIdx.x;
  double abs_d = 0.0, sq_d = 0.0;
  if (t < plane * C) {
    const int c = static_cast<int>(t / plane);
    const size_t pix = t % plane;
    const int y = static_cast<int>(pix / W), x = static_cast<int>(pix % W);
    float bl[3];
    for (int k = 0; k < 3; ++k) {
      const float* col = hb + (static_cast<size_t>(c) * 3 + k) * plane + x;
      bl[k] = Blur1D(w, y, H, [&](int i) { return col[static_cast<size_t>(i) * W]; });
    }
    const float av = a[t], bv = b[t];
    const float g_ssim = bl[0] + 2 * av * bl[1] + bv * bl[2];
    const float d = av - bv;
    const float sign = static_cast<float>(static_cast<int>(d > 0) - static_cast<int>(d < 0));
    grad[t] = wl1 * (sign * inv_n) - wssim * g_ssim;
    abs_d = fabs(static_cast<double>(d));
    const double dd = static_cast<double>(av) - bv;
    sq_d = dd * dd;
  }
  const double s_abs = Reduce(storage).Sum(abs_d);
  __syncthreads();  // the temp storage is reused
  const double s_sq = Reduce(storage).Sum(sq_d);
  if (threadIdx.x == 0) {
    atomicAdd(sums + 1, s_abs);
    atomicAdd(sums + 2, s_sq);
  }
}

}  // namespace

DeviceLossSums DevicePhotometricLoss(int C, int H, int W, const float* rendered, const float* target,
                                     double ssim_lambda, float* grad, LossScratch* s) {
  static const Window window = MakeWindow();
  const size_t plane = static_cast<size_t>(H) * W, n = plane * C;
  DeviceLossSums out;
  if (n == 0) return out;
  const float inv_n = static_cast<float>(1.0 / static_cast<double>(n));
  float* hb = s->blurred.Reserve(n * 4);
  float* adj = s->adjoints.Reserve(n * 3);
  s->sums.Zero(3);
  const unsigned blocks = BlocksFor(n, kThreads);
  CARF_LAUNCH(HorizontalMomentsKernel, blocks, kThreads)(window, C, H, W, rendered, target, hb);
  CARF_CUDA_CHECK_LAUNCH("HorizontalMomentsKernel");
  CARF_LAUNCH(VerticalSsimKernel, blocks, kThreads)(window, C, H, W, inv_n, hb, adj, s->sums.data());
  CARF_CUDA_CHECK_LAUNCH("VerticalSsimKernel");
  CARF_LAUNCH(HorizontalAdjointsKernel, blocks, kThreads)(window, C, H, W, adj, hb);
  CARF_CUDA_CHECK_LAUNCH("HorizontalAdjointsKernel");
  CARF_LAUNCH(VerticalCombineKernel, blocks, kThreads)(window, C, H, W, inv_n, static_cast<float>(1.0 - ssim_lambda),
                                              static_cast<float>(ssim_lambda), rendered, target, hb, grad,
                                              s->sums.data());
  CARF_CUDA_CHECK_LAUNCH("VerticalCombineKernel");
  double sums[3];
  CARF_CUDA_CHECK(cudaMemcpy(sums, s->sums.data(), sizeof(sums), cudaMemcpyDeviceToHost));
  out.ssim = sums[0] / static_cast<double>(n);
  out.abs_sum = sums[1];
  out.sq_sum = sums[2];
  return out;
}

}  // namespace carf::gs_train::cuda
