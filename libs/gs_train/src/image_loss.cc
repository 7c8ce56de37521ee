#include "carf/gs_train/image_loss.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::gs_train {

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

// Two consecutive output rows of the vertical pass from the kWindow + 1
// cached rows around them (rows[0 .. 10] for the first, rows[1 .. 11] for
// the second): per output g[5] r5 + sum over the tap pairs g[k] (r_k +
// r_{10-k}), in that order (the horizontal pass's), in registers over one
// sweep of the rows.
template <typename T>
CARF_LOSS_CLONES void VerticalRowPair(const std::array<T, kWindow>& g, const T* const* rows, int w, T* __restrict out0,
                                      T* __restrict out1) {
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
  const T* __restrict r11 = rows[11];
  const T g0 = g[0], g1 = g[1], g2 = g[2], g3 = g[3], g4 = g[4], g5 = g[5];
  for (int x = 0; x < w; ++x) {
    T a = g5 * r5[x];
    a += g0 * (r0[x] + r10[x]);
    a += g1 * (r1[x] + r9[x]);
    a += g2 * (r2[x] + r8[x]);
    a += g3 * (r3[x] + r7[x]);
    a += g4 * (r4[x] + r6[x]);
    out0[x] = a;
    T b = g5 * r6[x];
    b += g0 * (r1[x] + r11[x]);
    b += g1 * (r2[x] + r10[x]);
    b += g2 * (r3[x] + r9[x]);
    b += g3 * (r4[x] + r8[x]);
    b += g4 * (r5[x] + r7[x]);
    out1[x] = b;
  }
}

// The horizontal pass of the separable zero-padded "same" blur over one
// image row of width w, into out: the interior straight from the row, the
// kRadius outputs at each end from a short zero-padded copy in `edge`
// (4 kRadius values; the whole row, padded, when it is narrow: w + 2 kRadius).
// The window is symmetric, so the blur is also its own adjoint (the
// backward). The taps are paired around the centre (g[k] = g[10 - k]): 6
// products and 10 sums per output and pass.
template <typename T>
void HorizontalBlur(const std::array<T, kWindow>& g, const T* row, int w, T* edge, T* out) {
  if (w < 4 * kRadius) {
    std::fill_n(edge, w + 2 * kRadius, T(0));
    std::copy_n(row, w, edge + kRadius);
    HorizontalRow(g, edge, w, out);
    return;
  }
  HorizontalRow(g, row, w - 2 * kRadius, out + kRadius);
  std::fill_n(edge, kRadius, T(0));  // kRadius zeros, 2 kRadius values, kRadius zeros
  std::copy_n(row, 2 * kRadius, edge + kRadius);
  HorizontalRow(g, edge, kRadius, out);
  std::copy_n(row + w - 2 * kRadius, 2 * kRadius, edge);
  std::fill_n(edge + 2 * kRadius, kRadius, T(0));
  HorizontalRow(g, edge, kRadius, out + w - kRadius);
}

// Rows [y0, y1) of the blurs of K planes of one H x W image at once, two
// rows at a time: row(k, y, dst) supplies image row y of plane k (a pointer
// into the plane, or the row computed into dst), its horizontal pass goes
// into a ring of kRing rows per plane (small enough to stay in cache), and
// each pair of output rows is the vertical pass over the ring's rows around
// them (rows outside the image are zero): emit(y, outs) receives the K
// blurred rows of row y, in increasing y. The
// rows of the band's halo (kRadius on each side) are blurred horizontally
// again by the neighbouring band: each output value is computed exactly as
// by a blur of the whole plane.
template <typename T, int K, typename RowFn, typename EmitFn>
void BlurBand(int h, int w, int y0, int y1, const std::array<T, kWindow>& g, std::vector<T>* scratch, RowFn&& row,
              EmitFn&& emit) {
  constexpr int kRing = kWindow + 1;
  const size_t W = static_cast<size_t>(w);
  // K rings of kRing rows, one zero row, 2 K output rows, K input rows, the
  // edge copy (all written before they are read, but the zero row).
  scratch->resize(W * (K * kRing + 1 + 3 * K) + W + 4 * kRadius);
  T* ring = scratch->data();
  T* zeros = ring + W * K * kRing;
  std::fill_n(zeros, W, T(0));
  T* outs = ring + W * (K * kRing + 1);
  T* ins = outs + 2 * W * K;
  T* edge = ins + W * K;
  auto horizontal = [&](int y) {
    for (int k = 0; k < K; ++k)
      HorizontalBlur(g, row(k, y, ins + W * k), w, edge, ring + W * (static_cast<size_t>(k) * kRing + y % kRing));
  };
  for (int y = std::max(0, y0 - kRadius); y < std::min(h, y0 + kRadius); ++y) horizontal(y);
  T* out_rows[2][K];
  for (int k = 0; k < K; ++k) {
    out_rows[0][k] = outs + W * k;
    out_rows[1][k] = outs + W * (K + k);
  }
  for (int y = y0; y < y1; y += 2) {
    const bool pair = y + 1 < y1;
    for (int yy = y + kRadius; yy <= y + kRadius + (pair ? 1 : 0); ++yy)
      if (yy < h) horizontal(yy);
    for (int k = 0; k < K; ++k) {
      const T* rows[kRing];
      for (int t = 0; t < kRing; ++t) {
        const int yy = y + t - kRadius;
        // A band's last row alone: its pair's extra row reads zeros, and that
        // output is not emitted.
        rows[t] = yy >= 0 && yy < h && (pair || t < kWindow) ? ring + W * (static_cast<size_t>(k) * kRing + yy % kRing)
                                                               : zeros;
      }
      VerticalRowPair(g, rows, w, out_rows[0][k], out_rows[1][k]);
    }
    emit(y, static_cast<const T* const*>(out_rows[0]));
    if (pair) emit(y + 1, static_cast<const T* const*>(out_rows[1]));
  }
}

// Row bands of the fused SSIM passes: fixed by the image height (not by the
// thread count), so that results do not depend on the machine.
constexpr int kBandRows = 64;

// The SSIM map of n pixels from the blurred moments mu_a, mu_b, E[a^2 + b^2]
// and E[ab] (SSIM needs the two variances only through their sum, and the
// blur is linear: one blur of a^2 + b^2 instead of two), and with kGrad its
// partial derivatives with respect to mu_a, E[a^2 + b^2] (= those with
// respect to E[a^2]) and E[ab] (scaled by s).
template <typename T, bool kGrad>
CARF_LOSS_CLONES void SsimMapBlock(const T* __restrict mu_a, const T* __restrict mu_b, const T* __restrict e_sq,
                  const T* __restrict e_ab, T s, size_t n, T* __restrict map_out,
                  T* __restrict d_mu, T* __restrict d_aa, T* __restrict d_ab) {
  for (size_t i = 0; i < n; ++i) {
    const T ma = mu_a[i], mb = mu_b[i];
    const T m2 = ma * ma + mb * mb;
    const T s_ab = e_ab[i] - ma * mb;
    const T a1 = 2 * ma * mb + T(kC1), a2 = 2 * s_ab + T(kC2);
    const T b1 = m2 + T(kC1), b2 = (e_sq[i] - m2) + T(kC2);  // s_aa + s_bb + C2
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

// Sums of many values in double, in kSumLanes interleaved partial sums (lane
// l takes elements l, l + kSumLanes, ...; independent chains, which
// vectorise), then the lanes in order: a fixed order, so deterministic.
constexpr int kSumLanes = 8;

inline double LaneTotal(const double* lanes) {
  double s = 0;
  for (int l = 0; l < kSumLanes; ++l) s += lanes[l];
  return s;
}

template <typename T>
CARF_LOSS_CLONES void AddToLanes(const T* __restrict v, size_t n, double* __restrict lanes) {
  size_t i = 0;
  for (; i + kSumLanes <= n; i += kSumLanes)
    for (int l = 0; l < kSumLanes; ++l) lanes[l] += static_cast<double>(v[i + l]);
  for (int l = 0; i < n; ++i, ++l) lanes[l] += static_cast<double>(v[i]);
}

// PSNR in dB of [0, 1] images from their mean squared error (inf when 0).
double PsnrFromMse(double mse) {
  return mse > 0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
}

// One band of PhotometricLossAndGradient's pass: the gradient
// wl1 sign(d) / n - wssim dSSIM, and the sums of |d| and d^2 in double.
CARF_LOSS_CLONES void CombineBand(const float* __restrict a, const float* __restrict b, const float* __restrict g_ssim, size_t n,
                 float wl1, float wssim, float inv_n, float* __restrict grad, double* abs_sum, double* sq_sum) {
  for (size_t i = 0; i < n; ++i) {
    const float d = a[i] - b[i];
    // L1's gradient sign(d) / n, written branch-free (the sign is noise).
    const float sign = static_cast<float>(static_cast<int>(d > 0) - static_cast<int>(d < 0));
    grad[i] = wl1 * (sign * inv_n) - wssim * g_ssim[i];
  }
  double sa[kSumLanes] = {}, sq[kSumLanes] = {};
  auto add = [&](int l, size_t j) {
    sa[l] += std::abs(static_cast<double>(a[j] - b[j]));
    const double dd = static_cast<double>(a[j]) - b[j];
    sq[l] += dd * dd;
  };
  size_t i = 0;
  for (; i + kSumLanes <= n; i += kSumLanes)
    for (int l = 0; l < kSumLanes; ++l) add(l, i + l);
  for (int l = 0; i < n; ++i, ++l) add(l, i);
  *abs_sum = LaneTotal(sa);
  *sq_sum = LaneTotal(sq);
}

}  // namespace

// Buffers of one Ssim call, kept per calling thread so that a training loop
// does not page-fault fresh buffers at every step.
template <typename T>
struct SsimBuffers {
  std::vector<T> adjoints;                // per channel: d_mu, d_aa, d_ab
  std::vector<std::vector<T>> scratch;    // per pool slot (BlurBand)
  std::vector<std::vector<T>> map_row;    // per pool slot: one row of the SSIM map
};

// Two fused passes over row bands of each channel. The first blurs the four
// moments (a, b, a^2 + b^2, ab: the products formed per row) and evaluates
// the SSIM map and, for the gradient, its partials with respect to mu_a,
// E[a^2] and E[ab] per output row: only those three adjoint planes are
// written. The second blurs the adjoints (the blur is self-adjoint) and
// combines them with a and b into the gradient. Every value is computed as
// by whole-plane blurs, the same operations in the same order.
template <typename T>
T Ssim(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a) {
  CARF_ASSERT(shape.size() > 0);
  const int h = shape.height, w = shape.width, C = shape.channels;
  const size_t plane = static_cast<size_t>(h) * w, W = static_cast<size_t>(w);
  const auto g = GaussianWindow<T>();
  const double inv_n = 1.0 / static_cast<double>(shape.size());
  ThreadPool& pool = ThreadPool::Global();
  // The calling thread's buffers, captured by reference: inside the tasks the
  // name of a thread_local would denote the worker's own (empty) instance.
  thread_local SsimBuffers<T> caller_buffers;
  SsimBuffers<T>& buf = caller_buffers;
  buf.scratch.resize(pool.num_threads());
  if (grad_a) buf.adjoints.resize(plane * 3 * C);
  buf.map_row.resize(pool.num_threads());
  // Tasks of both passes: (channel, row band) pairs; fn(task, c, y0, y1, slot)
  // for band rows [y0, y1) of channel c.
  const int bands = (h + kBandRows - 1) / kBandRows;
  auto for_each_band = [&](const auto& fn) {
    pool.ParallelForChunks(0, static_cast<std::ptrdiff_t>(C) * bands, [&](std::ptrdiff_t t0, std::ptrdiff_t t1, int slot) {
      for (std::ptrdiff_t task = t0; task < t1; ++task) {
        const int c = static_cast<int>(task / bands), band = static_cast<int>(task % bands);
        fn(task, c, static_cast<int>(static_cast<int64_t>(h) * band / bands),
           static_cast<int>(static_cast<int64_t>(h) * (band + 1) / bands), slot);
      }
    }, 1);
  };
  // Map totals per (channel, band), in double, summed in that order.
  std::vector<double> totals(static_cast<size_t>(C) * bands, 0.0);
  for_each_band([&](std::ptrdiff_t task, int c, int y0, int y1, int slot) {
    const T* pa = a + c * plane;
    const T* pb = b + c * plane;
    T* adj = grad_a ? buf.adjoints.data() + static_cast<size_t>(c) * 3 * plane : nullptr;
    // The moments' rows: a, b, a^2 + b^2, ab.
    auto moment_row = [&](int k, int y, T* dst) -> const T* {
      const T* __restrict ra = pa + static_cast<size_t>(y) * W;
      const T* __restrict rb = pb + static_cast<size_t>(y) * W;
      if (k == 0) return ra;
      if (k == 1) return rb;
      if (k == 2) {
        for (size_t i = 0; i < W; ++i) dst[i] = ra[i] * ra[i] + rb[i] * rb[i];
      } else {
        for (size_t i = 0; i < W; ++i) dst[i] = ra[i] * rb[i];
      }
      return dst;
    };
    double lanes[kSumLanes] = {};
    std::vector<T>& map_row = buf.map_row[slot];
    map_row.resize(W);
    T* map = map_row.data();
    auto emit = [&](int y, const T* const* m) {
      const size_t at = static_cast<size_t>(y) * W;
      if (adj) {
        SsimMapBlock<T, true>(m[0], m[1], m[2], m[3], T(inv_n), W, map, adj + at, adj + plane + at,
                              adj + 2 * plane + at);
      } else {
        SsimMapBlock<T, false>(m[0], m[1], m[2], m[3], T(inv_n), W, map, nullptr, nullptr, nullptr);
      }
      AddToLanes(map, W, lanes);
    };
    BlurBand<T, 4>(h, w, y0, y1, g, &buf.scratch[slot], moment_row, emit);
    totals[task] = LaneTotal(lanes);
  });
  if (grad_a) {
    grad_a->resize(shape.size());
    for_each_band([&](std::ptrdiff_t, int c, int y0, int y1, int slot) {
      const T* pa = a + c * plane;
      const T* pb = b + c * plane;
      const T* adj = buf.adjoints.data() + static_cast<size_t>(c) * 3 * plane;
      T* ga = grad_a->data() + c * plane;
      auto adjoint_row = [&](int k, int y, T*) -> const T* { return adj + k * plane + static_cast<size_t>(y) * W; };
      auto emit = [&](int y, const T* const* bl) {
        const size_t at = static_cast<size_t>(y) * W;
        for (size_t i = 0; i < W; ++i) ga[at + i] = bl[0][i] + 2 * pa[at + i] * bl[1][i] + pb[at + i] * bl[2][i];
      };
      BlurBand<T, 3>(h, w, y0, y1, g, &buf.scratch[slot], adjoint_row, emit);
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

}  // namespace carf::gs_train
