// The fit of the lift (lift.h, FitLiftLogits): Adam on per-query,
// per-Gaussian logits against the rendered pseudo masks, every query masked
// in a view rendered and back-projected together (up to 32 channels per pass).
#include <algorithm>
#include <cmath>

#include "carf/core/error.h"
#include "carf/refer/lift.h"
#include "carf/splat/rasterizer.h"

namespace carf::refer {

namespace {

// Softplus-form BCE with logits and its derivative, stable for any x.
double Bce(float x, float y) { return std::max(x, 0.0f) - x * y + std::log1p(std::exp(-std::fabs(x))); }
float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

}  // namespace

std::vector<double> FitLiftLogits(const TrainingSet& set, ViewRenderer& renderer, int steps, double lr,
                                  std::vector<QueryVotes>* votes) {
  const size_t n = static_cast<size_t>(set.positions.rows());
  const size_t nq = set.queries.size();
  CARF_ASSERT(votes->size() == nq);
  std::vector<double> history;
  if (steps <= 0) return history;
  // The queries to fit (masked, with support) start from the label rule.
  std::vector<std::vector<std::pair<size_t, size_t>>> on_view = MasksByView(set);
  for (size_t q = 0; q < nq; ++q) {
    QueryVotes& v = (*votes)[q];
    if (!set.queries[q].mask_views.empty() && v.total_support() > 0) v.logit = LiftLogits(v);
  }
  for (auto& here : on_view) {
    here.erase(std::remove_if(here.begin(), here.end(), [&](const auto& m) { return (*votes)[m.first].logit.empty(); }),
               here.end());
  }
  std::vector<std::vector<float>> grad(nq), m1(nq), m2(nq);
  for (size_t q = 0; q < nq; ++q) {
    if ((*votes)[q].logit.empty()) continue;
    grad[q].assign(n, 0.0f);
    m1[q].assign(n, 0.0f);
    m2[q].assign(n, 0.0f);
  }
  constexpr size_t kChunk = static_cast<size_t>(splat::kMaxChannels);
  constexpr float kBeta1 = 0.9f, kBeta2 = 0.999f, kEps = 1e-12f;
  std::vector<float> values, image, dvalues;
  for (int step = 0; step < steps; ++step) {
    double objective = 0;
    for (size_t q = 0; q < nq; ++q) std::fill(grad[q].begin(), grad[q].end(), 0.0f);
    for (size_t view = 0; view < set.views.size(); ++view) {
      const auto& here = on_view[view];
      const size_t pixels = set.views[view].pixels();
      for (size_t first = 0; first < here.size(); first += kChunk) {
        const size_t count = std::min(kChunk, here.size() - first);
        values.resize(n * count);
        for (size_t c = 0; c < count; ++c) {
          const std::vector<float>& logit = (*votes)[here[first + c].first].logit;
          for (size_t i = 0; i < n; ++i) values[i * count + c] = logit[i];
        }
        renderer.RenderChannels(static_cast<int>(view), values.data(), static_cast<int>(count), &image);
        CARF_ASSERT(image.size() == pixels * count);
        // d(mean over the query's views of the mean pixel BCE) / d(rendered logit).
        for (size_t c = 0; c < count; ++c) {
          const auto [q, k] = here[first + c];
          const std::vector<uint8_t>& mask = set.queries[q].masks[k];
          const double scale = 1.0 / (static_cast<double>(pixels) * set.queries[q].mask_views.size());
          float* plane = image.data() + c * pixels;
          double loss = 0;
          for (size_t p = 0; p < pixels; ++p) {
            const float y = static_cast<float>(mask[p]) * (1.0f / 255.0f);
            loss += Bce(plane[p], y);
            plane[p] = static_cast<float>((Sigmoid(plane[p]) - y) * scale);
          }
          objective += loss * scale;
        }
        renderer.Backproject(static_cast<int>(view), image.data(), static_cast<int>(count), &dvalues);
        for (size_t c = 0; c < count; ++c) {
          std::vector<float>& g = grad[here[first + c].first];
          for (size_t i = 0; i < n; ++i) g[i] += dvalues[i * count + c];
        }
      }
    }
    history.push_back(objective);
    const float t = static_cast<float>(step + 1);
    const float c1 = 1.0f - std::pow(kBeta1, t), c2 = 1.0f - std::pow(kBeta2, t);
    for (size_t q = 0; q < nq; ++q) {
      std::vector<float>& logit = (*votes)[q].logit;
      if (logit.empty()) continue;
      for (size_t i = 0; i < n; ++i) {
        if ((*votes)[q].support[i] <= 0) continue;
        const float g = grad[q][i];
        m1[q][i] = kBeta1 * m1[q][i] + (1 - kBeta1) * g;
        m2[q][i] = kBeta2 * m2[q][i] + (1 - kBeta2) * g * g;
        logit[i] -= static_cast<float>(lr) * (m1[q][i] / c1) / (std::sqrt(m2[q][i] / c2) + kEps);
      }
    }
  }
  return history;
}

}  // namespace carf::refer
