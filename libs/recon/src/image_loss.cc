#include "carf/recon/image_loss.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::recon {

namespace {

constexpr int kWindow = 11;
constexpr int kRadius = kWindow / 2;
constexpr double kSigma = 1.5;
constexpr double kC1 = 0.01 * 0.01;
constexpr double kC2 = 0.03 * 0.03;

template <typename T>
std::array<T, kWindow> GaussianWindow() {
  std::array<double, kWindow> w{};
  double sum = 0;
  for (int i = 0; i < kWindow; ++i) {
    const double d = i - kRadius;
    w[i] = std::exp(-d * d / (2 * kSigma * kSigma));
    sum += w[i];
  }
  std::array<T, kWindow> out{};
  for (int i = 0; i < kWindow; ++i) out[i] = static_cast<T>(w[i] / sum);
  return out;
}

// The hot loops (the blur's two passes, the SSIM map, the loss combination)
// are also compiled for AVX2 and picked at run time (GCC function
// multiversioning); the same operations in the same order, no contraction
// (plain avx2 has no FMA), so results are identical either way.
// (ifunc resolution: glibc on x86-64 Linux, GCC.)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__)
#define CARF_LOSS_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define CARF_LOSS_CLONES
#endif

// w outputs of the horizontal pass: out[x] is the window centred on p[x + 5]
// (p starts kRadius values before the first output's centre).
template <typename T>
CARF_LOSS_CLONES void HorizontalRow(const std::array<T, kWindow>& g, const T* __restrict p, int w, T* __restrict out) {
  const T g0 = g[0], g1 = g[1], g2 = g[2], g3 = g[3], g4 = g[4], g5 = g[5];
  for (int x = 0; x < w; ++x) {
    T acc = g5 * p[x + 5];
    acc += g0 * (p[x] + p[x + 10]);
    acc += g1 * (p[x + 1] + p[x + 9]);
    acc += g2 * (p[x + 2] + p[x + 8]);
    acc += g3 * (p[x + 3] + p[x + 7]);
    acc += g4 * (p[x + 4] + p[x + 6]);
    out[x] = acc;
  }
}

// One output row of the vertical pass from the kWindow cached rows around it:
// g[5] r5 + sum over the tap pairs g[k] (r_k + r_{10-k}), in that order (the
// horizontal pass's), in registers over one sweep of the row.
template <typename T>
CARF_LOSS_CLONES void VerticalRow(const std::array<T, kWindow>& g, const T* const* rows, int w, T* __restrict out) {
  static_assert(kWindow == 11, "five tap pairs");
  const T* __restrict r0 = rows[0];
  const T* __restrict r1 = rows[1];
  const T* __restrict r2 = rows[2];
  const T* __restrict r3 = rows[3];
  const T* __restrict r4 = rows[4];
  const T* __restrict r5 = rows[5];
  const T* __restrict r6 = rows[6];
  const T* __restrict r7 = rows[7];
  const T* __restrict r8 = rows[8];
  const T* __restrict r9 = rows[9];
  const T* __restrict r10 = rows[10];
  const T g0 = g[0], g1 = g[1], g2 = g[2], g3 = g[3], g4 = g[4], g5 = g[5];
  for (int x = 0; x < w; ++x) {
    T acc = g5 * r5[x];
    acc += g0 * (r0[x] + r10[x]);
    acc += g1 * (r1[x] + r9[x]);
    acc += g2 * (r2[x] + r8[x]);
    acc += g3 * (r3[x] + r7[x]);
    acc += g4 * (r4[x] + r6[x]);
    out[x] = acc;
  }
}

// Separable zero-padded "same" blur of one H x W plane. The window is
// symmetric, so this is also its own adjoint (used by the backward). The taps
// are paired around the centre (g[k] = g[10 - k]): 6 products and 10 sums
// per output and pass.
template <typename T>
void Blur(const T* in, int h, int w, const std::array<T, kWindow>& g, std::vector<T>* tmp, T* out) {
  // Row by row: horizontally blurred rows go into a ring of kWindow rows
  // (small enough to stay in cache), and each output row is the vertical
  // blur of the ring's rows around it; rows outside the image are zero.
  const size_t W = static_cast<size_t>(w);
  tmp->assign(W * (kWindow + 2) + 2 * kRadius, T(0));
  T* ring = tmp->data();                 // kWindow rows
  const T* zeros = ring + W * kWindow;   // one zero row
  T* padded = ring + W * (kWindow + 1);  // w + 2 kRadius, zero ends
  // The interior straight from the image row; the kRadius outputs at each
  // end from a short zero-padded copy (the whole row when it is narrow).
  auto horizontal = [&](int y, T* trow) {
    const T* row = in + static_cast<size_t>(y) * W;
    if (w < 4 * kRadius) {
      std::copy_n(row, w, padded + kRadius);
      HorizontalRow(g, padded, w, trow);
      return;
    }
    HorizontalRow(g, row, w - 2 * kRadius, trow + kRadius);
    T* edge = padded;  // kRadius zeros, 2 kRadius values, kRadius zeros
    std::fill_n(edge, kRadius, T(0));
    std::copy_n(row, 2 * kRadius, edge + kRadius);
    HorizontalRow(g, edge, kRadius, trow);
    std::copy_n(row + w - 2 * kRadius, 2 * kRadius, edge);
    std::fill_n(edge + 2 * kRadius, kRadius, T(0));
    HorizontalRow(g, edge, kRadius, trow + w - kRadius);
  };
  for (int y = 0; y < std::min(h, kRadius); ++y) horizontal(y, ring + W * (y % kWindow));
  for (int y = 0; y < h; ++y) {
    if (y + kRadius < h) horizontal(y + kRadius, ring + W * ((y + kRadius) % kWindow));
    const T* rows[kWindow];
    for (int k = 0; k < kWindow; ++k) {
      const int yy = y + k - kRadius;
      rows[k] = yy >= 0 && yy < h ? ring + W * (yy % kWindow) : zeros;
    }
    VerticalRow(g, rows, w, out + static_cast<size_t>(y) * W);
  }
}

// The SSIM map of n pixels from the blurred moments, and with kGrad its
// partial derivatives with respect to mu_a, E[a^2] and E[ab] (scaled by s).
template <typename T, bool kGrad>
CARF_LOSS_CLONES void SsimMapBlock(const T* __restrict mu_a, const T* __restrict mu_b, const T* __restrict e_aa,
                  const T* __restrict e_bb, const T* __restrict e_ab, T s, size_t n, T* __restrict map_out,
                  T* __restrict d_mu, T* __restrict d_aa, T* __restrict d_ab) {
  for (size_t i = 0; i < n; ++i) {
    const T ma = mu_a[i], mb = mu_b[i];
    const T s_aa = e_aa[i] - ma * ma, s_bb = e_bb[i] - mb * mb, s_ab = e_ab[i] - ma * mb;
    const T a1 = 2 * ma * mb + T(kC1), a2 = 2 * s_ab + T(kC2);
    const T b1 = ma * ma + mb * mb + T(kC1), b2 = s_aa + s_bb + T(kC2);
    // One division: 1 / b1 = b2 r and 1 / b2 = b1 r with r = 1 / (b1 b2).
    const T r = T(1) / (b1 * b2);
    const T map = (a1 * a2) * r;
    map_out[i] = map;
    if constexpr (kGrad) {
      d_mu[i] = s * ((2 * mb * a2 - 2 * mb * a1) * r - map * (2 * ma * (b2 * r) - 2 * ma * (b1 * r)));
      d_aa[i] = s * (-map * (b1 * r));
      d_ab[i] = s * (2 * a1 * r);
    }
  }
}

// PSNR in dB of [0, 1] images from their mean squared error (inf when 0).
double PsnrFromMse(double mse) {
  return mse > 0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
}

// One band of PhotometricLossAndGradient's pass: the gradient
// wl1 sign(d) / n - wssim dSSIM, and the sums of |d| and d^2 in double.
CARF_LOSS_CLONES void CombineBand(const float* __restrict a, const float* __restrict b, const float* __restrict g_ssim, size_t n,
                 float wl1, float wssim, float inv_n, float* __restrict grad, double* abs_sum, double* sq_sum) {
  double sa = 0, sq = 0;
  for (size_t i = 0; i < n; ++i) {
    const float d = a[i] - b[i];
    sa += std::abs(static_cast<double>(d));
    const double dd = static_cast<double>(a[i]) - b[i];
    sq += dd * dd;
    // L1's gradient sign(d) / n, written branch-free (the sign is noise).
    const float sign = static_cast<float>(static_cast<int>(d > 0) - static_cast<int>(d < 0));
    grad[i] = wl1 * (sign * inv_n) - wssim * g_ssim[i];
  }
  *abs_sum = sa;
  *sq_sum = sq;
}

}  // namespace

// Planes of one Ssim call, kept per calling thread so that a training loop
// does not page-fault fresh buffers at every step.
template <typename T>
struct SsimBuffers {
  // Per channel: mu_a, mu_b, E[a^2], E[b^2], E[ab]; then d_mu, d_aa, d_ab.
  std::vector<T> moments, adjoints;
  std::vector<std::vector<T>> tmp, prod;  // per pool slot
};

template <typename T>
T Ssim(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a) {
  CARF_ASSERT(shape.size() > 0);
  const int h = shape.height, w = shape.width, C = shape.channels;
  const size_t plane = static_cast<size_t>(h) * w;
  const auto g = GaussianWindow<T>();
  const double inv_n = 1.0 / static_cast<double>(shape.size());
  ThreadPool& pool = ThreadPool::Global();
  // The calling thread's buffers, captured by reference: inside the tasks the
  // name of a thread_local would denote the worker's own (empty) instance.
  thread_local SsimBuffers<T> caller_buffers;
  SsimBuffers<T>& buf = caller_buffers;
  buf.moments.resize(plane * 5 * C);
  buf.tmp.resize(pool.num_threads());
  buf.prod.resize(pool.num_threads());
  // Independent blurs as separate tasks (5 per channel, then 3 per channel
  // for the gradient), so that two threads stay busy with three channels.
  // Each task writes only its own plane: results do not depend on scheduling.
  auto moment = [&](std::ptrdiff_t task, int slot) {
    const int c = static_cast<int>(task / 5), m = static_cast<int>(task % 5);
    const T* pa = a + c * plane;
    const T* pb = b + c * plane;
    T* out = buf.moments.data() + (static_cast<size_t>(c) * 5 + m) * plane;
    if (m < 2) return Blur(m == 0 ? pa : pb, h, w, g, &buf.tmp[slot], out);
    std::vector<T>& prod = buf.prod[slot];
    prod.resize(plane);
    const T* x = m == 3 ? pb : pa;
    const T* y = m == 2 ? pa : pb;
    for (size_t i = 0; i < plane; ++i) prod[i] = x[i] * y[i];
    Blur(prod.data(), h, w, g, &buf.tmp[slot], out);
  };
  pool.ParallelForChunks(0, 5 * C, [&](std::ptrdiff_t b0, std::ptrdiff_t e0, int slot) {
    for (std::ptrdiff_t t = b0; t < e0; ++t) moment(t, slot);
  });
  if (grad_a) buf.adjoints.resize(plane * 3 * C);
  // The map and its partial derivatives over fixed bands of rows (partial
  // totals summed in band order: the result does not depend on scheduling).
  constexpr int kBands = 8;
  std::vector<double> totals(static_cast<size_t>(C) * kBands, 0.0);
  pool.ParallelFor(0, C * kBands, [&](std::ptrdiff_t task) {
    const int c = static_cast<int>(task / kBands), band = static_cast<int>(task % kBands);
    const T* mom = buf.moments.data() + static_cast<size_t>(c) * 5 * plane;
    const T *mu_a = mom, *mu_b = mom + plane, *e_aa = mom + 2 * plane, *e_bb = mom + 3 * plane,
            *e_ab = mom + 4 * plane;
    T* adj = grad_a ? buf.adjoints.data() + static_cast<size_t>(c) * 3 * plane : nullptr;
    const size_t i0 = static_cast<size_t>(h * band / kBands) * w, i1 = static_cast<size_t>(h * (band + 1) / kBands) * w;
    // Blocks of the band: the map (and its partials) in a loop without a
    // serial dependency, so that it vectorises; then the block's values
    // summed in double, in order.
    constexpr size_t kBlock = 256;
    T map[kBlock];
    double total = 0;
    for (size_t b0 = i0; b0 < i1; b0 += kBlock) {
      const size_t n = std::min(kBlock, i1 - b0);
      if (adj) {
        SsimMapBlock<T, true>(mu_a + b0, mu_b + b0, e_aa + b0, e_bb + b0, e_ab + b0, T(inv_n), n, map, adj + b0,
                              adj + plane + b0, adj + 2 * plane + b0);
      } else {
        SsimMapBlock<T, false>(mu_a + b0, mu_b + b0, e_aa + b0, e_bb + b0, e_ab + b0, T(inv_n), n, map, nullptr,
                               nullptr, nullptr);
      }
      for (size_t j = 0; j < n; ++j) total += static_cast<double>(map[j]);
    }
    totals[task] = total;
  });
  if (grad_a) {
    // The blur is self-adjoint (symmetric window, zero padding). The moment
    // planes are free now: the blurred adjoints go there.
    T* blurred = buf.moments.data();
    pool.ParallelForChunks(0, 3 * C, [&](std::ptrdiff_t b0, std::ptrdiff_t e0, int slot) {
      for (std::ptrdiff_t t = b0; t < e0; ++t)
        Blur(buf.adjoints.data() + t * plane, h, w, g, &buf.tmp[slot], blurred + t * plane);
    });
    grad_a->resize(shape.size());
    pool.ParallelFor(0, C * kBands, [&](std::ptrdiff_t task) {
      const int c = static_cast<int>(task / kBands), band = static_cast<int>(task % kBands);
      const T* pa = a + c * plane;
      const T* pb = b + c * plane;
      const T* bl = blurred + static_cast<size_t>(c) * 3 * plane;
      T* ga = grad_a->data() + c * plane;
      const size_t i0 = static_cast<size_t>(h * band / kBands) * w, i1 = static_cast<size_t>(h * (band + 1) / kBands) * w;
      for (size_t i = i0; i < i1; ++i) ga[i] = bl[i] + 2 * pa[i] * bl[plane + i] + pb[i] * bl[2 * plane + i];
    });
  }
  double total = 0;
  for (double t : totals) total += t;
  return static_cast<T>(total * inv_n);
}

template <typename T>
T L1(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a) {
  const size_t n = shape.size();
  CARF_ASSERT(n > 0);
  if (grad_a) grad_a->resize(n);
  double sum = 0;
  const T inv_n = T(1.0 / static_cast<double>(n));
  for (size_t i = 0; i < n; ++i) {
    const T d = a[i] - b[i];
    sum += std::abs(static_cast<double>(d));
    if (grad_a) (*grad_a)[i] = d > 0 ? inv_n : (d < 0 ? -inv_n : T(0));
  }
  return static_cast<T>(sum / static_cast<double>(n));
}

template float Ssim<float>(const PlanarImageShape&, const float*, const float*, std::vector<float>*);
template double Ssim<double>(const PlanarImageShape&, const double*, const double*, std::vector<double>*);
template float L1<float>(const PlanarImageShape&, const float*, const float*, std::vector<float>*);
template double L1<double>(const PlanarImageShape&, const double*, const double*, std::vector<double>*);

PhotometricLoss PhotometricLossAndGradient(const PlanarImageShape& shape, const float* rendered,
                                           const float* target, double ssim_lambda, std::vector<float>* grad) {
  CARF_ASSERT(shape.size() > 0);
  thread_local std::vector<float> caller_ssim_grad;  // reused across calls (see Ssim)
  std::vector<float>& g_ssim = caller_ssim_grad;
  PhotometricLoss out;
  out.ssim = Ssim<float>(shape, rendered, target, &g_ssim);
  const size_t n = shape.size();
  grad->resize(n);
  float* gr = grad->data();
  const float wl1 = static_cast<float>(1.0 - ssim_lambda), wssim = static_cast<float>(ssim_lambda);
  const float inv_n = static_cast<float>(1.0 / static_cast<double>(n));
  // L1 and squared-error sums per fixed band, in double, then in band order.
  constexpr int kBands = 16;
  std::array<double, kBands> abs_sum{}, sq_sum{};
  ThreadPool::Global().ParallelFor(0, kBands, [&](std::ptrdiff_t band) {
    const size_t i0 = n * band / kBands, i1 = n * (band + 1) / kBands;
    CombineBand(rendered + i0, target + i0, g_ssim.data() + i0, i1 - i0, wl1, wssim, inv_n, gr + i0,
                &abs_sum[band], &sq_sum[band]);
  });
  double sa = 0, sq = 0;
  for (int b = 0; b < kBands; ++b) {
    sa += abs_sum[b];
    sq += sq_sum[b];
  }
  out.l1 = sa / static_cast<double>(n);
  out.loss = (1.0 - ssim_lambda) * out.l1 + ssim_lambda * (1.0 - out.ssim);
  out.psnr = PsnrFromMse(sq / static_cast<double>(n));
  return out;
}

double Psnr(const PlanarImageShape& shape, const float* a, const float* b) {
  double sum = 0;
  for (size_t i = 0; i < shape.size(); ++i) {
    const double d = static_cast<double>(a[i]) - b[i];
    sum += d * d;
  }
  return PsnrFromMse(sum / static_cast<double>(shape.size()));
}

}  // namespace carf::recon
