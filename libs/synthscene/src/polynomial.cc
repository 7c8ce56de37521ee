#include "carf/synthscene/polynomial.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"

namespace carf::synth {

double EvaluatePolynomial(const std::vector<double>& coeffs, double t) {
  double v = 0.0;
  for (size_t k = coeffs.size(); k-- > 0;) v = v * t + coeffs[k];
  return v;
}

std::vector<double> SolveQuadratic(double a, double b, double c) {
  if (a == 0.0) {
    if (b == 0.0) return {};
    return {-c / b};
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return {};
  if (disc == 0.0) return {-b / (2.0 * a)};
  // q has the sign of b, so b + sign(b) sqrt(disc) never cancels.
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r0 = q / a;
  double r1 = (q != 0.0) ? c / q : -r0;
  if (r0 > r1) std::swap(r0, r1);
  return {r0, r1};
}

namespace {

std::vector<double> Derivative(const std::vector<double>& coeffs) {
  std::vector<double> d;
  for (size_t k = 1; k < coeffs.size(); ++k) d.push_back(coeffs[k] * static_cast<double>(k));
  return d;
}

// The root of a polynomial that is monotone on [a, b] with f(a), f(b) of
// opposite signs: Newton steps, falling back to bisection whenever a step
// leaves the bracket, until the bracket or the step is at rounding level.
double MonotoneRoot(const std::vector<double>& p, const std::vector<double>& dp, double a,
                    double b, double fa) {
  double t = 0.5 * (a + b);
  for (int iter = 0; iter < 200; ++iter) {
    const double f = EvaluatePolynomial(p, t);
    if (f == 0.0) return t;
    if ((f < 0.0) == (fa < 0.0)) {
      a = t;
      fa = f;
    } else {
      b = t;
    }
    const double df = EvaluatePolynomial(dp, t);
    double next = (df != 0.0) ? t - f / df : 0.5 * (a + b);
    if (!(next > a && next < b)) next = 0.5 * (a + b);
    if (std::abs(next - t) <= 1e-15 * std::max(1.0, std::abs(t)) || b - a <= 1e-15 * std::max(1.0, std::abs(t))) {
      return next;
    }
    t = next;
  }
  return t;
}

}  // namespace

std::vector<double> RealRootsInInterval(const std::vector<double>& coeffs_in, double lo, double hi,
                                        double touch_tolerance) {
  std::vector<double> coeffs = coeffs_in;
  // Drop vanishing leading coefficients (relative to the largest one).
  double scale = 0.0;
  for (double c : coeffs) scale = std::max(scale, std::abs(c));
  if (scale == 0.0) return {};
  while (coeffs.size() > 1 && std::abs(coeffs.back()) <= 1e-300) coeffs.pop_back();
  CARF_ASSERT(coeffs.size() <= 5);
  const size_t degree = coeffs.size() - 1;
  std::vector<double> roots;
  if (degree == 0) return roots;
  if (degree <= 2) {
    const double a = degree == 2 ? coeffs[2] : 0.0;
    for (double r : SolveQuadratic(a, coeffs[1], coeffs[0])) {
      if (r >= lo && r <= hi) roots.push_back(r);
    }
    return roots;
  }
  const std::vector<double> dp = Derivative(coeffs);
  // Interval break points: lo, the critical points inside, hi.
  std::vector<double> knots = {lo};
  for (double r : RealRootsInInterval(dp, lo, hi, touch_tolerance)) {
    if (r > knots.back()) knots.push_back(r);
  }
  if (hi > knots.back()) knots.push_back(hi);
  std::vector<double> values(knots.size());
  for (size_t i = 0; i < knots.size(); ++i) values[i] = EvaluatePolynomial(coeffs, knots[i]);
  const double touch = touch_tolerance * scale;
  for (size_t i = 0; i + 1 < knots.size(); ++i) {
    const double a = knots[i], b = knots[i + 1];
    const double fa = values[i], fb = values[i + 1];
    if (fa == 0.0) {
      if (roots.empty() || roots.back() != a) roots.push_back(a);
      continue;
    }
    if ((fa < 0.0) != (fb < 0.0) && fb != 0.0) {
      roots.push_back(MonotoneRoot(coeffs, dp, a, b, fa));
    } else if (i > 0 && std::abs(fa) <= touch) {
      // An interior extremum that just touches zero: a double root.
      if (roots.empty() || roots.back() != a) roots.push_back(a);
    }
  }
  if (values.back() == 0.0 && (roots.empty() || roots.back() != knots.back())) roots.push_back(knots.back());
  return roots;
}

}  // namespace carf::synth
