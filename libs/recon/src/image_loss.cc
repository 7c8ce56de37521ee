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

// Separable zero-padded "same" blur of one H x W plane. The window is
// symmetric, so this is also its own adjoint (used by the backward).
template <typename T>
void Blur(const T* in, int h, int w, const std::array<T, kWindow>& g, std::vector<T>* tmp, T* out) {
  // Horizontal pass over a zero-padded copy of each row, so the inner loop
  // has fixed bounds and vectorises; vertical pass row by row over x.
  tmp->assign(static_cast<size_t>(h) * w, T(0));
  std::vector<T> padded(static_cast<size_t>(w) + 2 * kRadius, T(0));
  for (int y = 0; y < h; ++y) {
    std::copy_n(in + static_cast<size_t>(y) * w, w, padded.begin() + kRadius);
    T* trow = tmp->data() + static_cast<size_t>(y) * w;
    for (int k = 0; k < kWindow; ++k) {
      const T gk = g[k];
      const T* src = padded.data() + k;
      for (int x = 0; x < w; ++x) trow[x] += gk * src[x];
    }
  }
  for (int y = 0; y < h; ++y) {
    const int k0 = std::max(0, kRadius - y), k1 = std::min(kWindow, h + kRadius - y);
    T* orow = out + static_cast<size_t>(y) * w;
    for (int x = 0; x < w; ++x) orow[x] = 0;
    for (int k = k0; k < k1; ++k) {
      const T gk = g[k];
      const T* trow = tmp->data() + static_cast<size_t>(y + k - kRadius) * w;
      for (int x = 0; x < w; ++x) orow[x] += gk * trow[x];
    }
  }
}

}  // namespace

template <typename T>
T Ssim(const PlanarImageShape& shape, const T* a, const T* b, std::vector<T>* grad_a) {
  CARF_ASSERT(shape.size() > 0);
  const int h = shape.height, w = shape.width;
  const size_t plane = static_cast<size_t>(h) * w;
  const auto g = GaussianWindow<T>();
  if (grad_a) grad_a->assign(shape.size(), T(0));
  const double inv_n = 1.0 / static_cast<double>(shape.size());
  // One channel per task on the global pool: channels are independent, each
  // writes only its own gradient plane and its own total, and the totals are
  // summed in channel order, so the result does not depend on scheduling.
  std::vector<double> totals(shape.channels, 0.0);
  ThreadPool::Global().ParallelFor(0, shape.channels, [&](std::ptrdiff_t c) {
    std::vector<T> tmp, mu_a(plane), mu_b(plane), e_aa(plane), e_bb(plane), e_ab(plane), prod(plane);
    std::vector<T> d_mu, d_aa, d_ab, blurred;
    if (grad_a) {
      d_mu.resize(plane);
      d_aa.resize(plane);
      d_ab.resize(plane);
      blurred.resize(plane);
    }
    const T* pa = a + c * plane;
    const T* pb = b + c * plane;
    Blur(pa, h, w, g, &tmp, mu_a.data());
    Blur(pb, h, w, g, &tmp, mu_b.data());
    for (size_t i = 0; i < plane; ++i) prod[i] = pa[i] * pa[i];
    Blur(prod.data(), h, w, g, &tmp, e_aa.data());
    for (size_t i = 0; i < plane; ++i) prod[i] = pb[i] * pb[i];
    Blur(prod.data(), h, w, g, &tmp, e_bb.data());
    for (size_t i = 0; i < plane; ++i) prod[i] = pa[i] * pb[i];
    Blur(prod.data(), h, w, g, &tmp, e_ab.data());
    double total = 0;
    for (size_t i = 0; i < plane; ++i) {
      const T ma = mu_a[i], mb = mu_b[i];
      const T s_aa = e_aa[i] - ma * ma, s_bb = e_bb[i] - mb * mb, s_ab = e_ab[i] - ma * mb;
      const T a1 = 2 * ma * mb + T(kC1), a2 = 2 * s_ab + T(kC2);
      const T b1 = ma * ma + mb * mb + T(kC1), b2 = s_aa + s_bb + T(kC2);
      const T map = (a1 * a2) / (b1 * b2);
      total += static_cast<double>(map);
      if (grad_a) {
        // map as a function of mu_a, E[a^2] and E[ab] (the blurred moments).
        const T s = T(inv_n);
        d_mu[i] = s * ((2 * mb * a2 - 2 * mb * a1) / (b1 * b2) - map * (2 * ma / b1 - 2 * ma / b2));
        d_aa[i] = s * (-map / b2);
        d_ab[i] = s * (2 * a1 / (b1 * b2));
      }
    }
    totals[c] = total;
    if (grad_a) {
      // The blur is self-adjoint (symmetric window, zero padding).
      T* ga = grad_a->data() + c * plane;
      Blur(d_mu.data(), h, w, g, &tmp, blurred.data());
      for (size_t i = 0; i < plane; ++i) ga[i] += blurred[i];
      Blur(d_aa.data(), h, w, g, &tmp, blurred.data());
      for (size_t i = 0; i < plane; ++i) ga[i] += 2 * pa[i] * blurred[i];
      Blur(d_ab.data(), h, w, g, &tmp, blurred.data());
      for (size_t i = 0; i < plane; ++i) ga[i] += pb[i] * blurred[i];
    }
  });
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
  std::vector<float> g_l1, g_ssim;
  PhotometricLoss out;
  out.l1 = L1<float>(shape, rendered, target, &g_l1);
  out.ssim = Ssim<float>(shape, rendered, target, &g_ssim);
  out.loss = (1.0 - ssim_lambda) * out.l1 + ssim_lambda * (1.0 - out.ssim);
  grad->resize(shape.size());
  const float wl1 = static_cast<float>(1.0 - ssim_lambda), wssim = static_cast<float>(ssim_lambda);
  for (size_t i = 0; i < shape.size(); ++i) (*grad)[i] = wl1 * g_l1[i] - wssim * g_ssim[i];
  return out;
}

double Psnr(const PlanarImageShape& shape, const float* a, const float* b) {
  double sum = 0;
  for (size_t i = 0; i < shape.size(); ++i) {
    const double d = static_cast<double>(a[i]) - b[i];
    sum += d * d;
  }
  const double mse = sum / static_cast<double>(shape.size());
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(1.0 / mse);
}

}  // namespace carf::recon
