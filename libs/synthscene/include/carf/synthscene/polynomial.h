// Real roots of low-degree polynomials inside an interval, for ray-primitive
// intersection (the torus gives a quartic).
//
// Closed-form quartic formulas lose many digits when roots cluster (grazing
// rays), so the quartic is solved by isolation instead: the roots of p' split
// [lo, hi] into pieces on which p is monotone, each piece holds at most one
// root, and that root is found by safeguarded Newton + bisection. p' is solved
// the same way, recursively, down to degree 1. Accuracy is limited only by the
// evaluation of p itself.
#pragma once

#include <vector>

namespace carf::synth {

// Real roots of a*t^2 + b*t + c = 0 (any a, including 0), ascending, computed
// with the cancellation-free form. Double roots appear once.
std::vector<double> SolveQuadratic(double a, double b, double c);

// Real roots in [lo, hi] of sum_k coeffs[k] * t^k (coeffs[0] is the constant;
// degree = coeffs.size() - 1, at most 4), ascending. Roots of even
// multiplicity (tangencies) are reported when |p| at the local extremum is
// below `touch_tolerance` times the coefficient scale.
std::vector<double> RealRootsInInterval(const std::vector<double>& coeffs, double lo, double hi,
                                        double touch_tolerance = 1e-12);

// Horner evaluation of sum_k coeffs[k] * t^k.
double EvaluatePolynomial(const std::vector<double>& coeffs, double t);

}  // namespace carf::synth
