// Finite-difference gradient checks for the double-precision instantiations of the networks and
// losses (STYLE.md practice 9): the analytic gradient must be non-zero, must not be bit-identical
// to the numeric one (so it was not computed by finite differences itself), and must agree with
// the central difference within a tolerance suited to double precision.
#ifndef AVDRL_TESTS_COMMON_NN_GRAD_CHECK_H_
#define AVDRL_TESTS_COMMON_NN_GRAD_CHECK_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace avdrl::testing {

struct GradCheckOptions {
  double step = 1e-6;           // central-difference step
  double rtol = 1e-6;           // |analytic - numeric| <= atol + rtol * max(|analytic|, |numeric|)
  double atol = 1e-9;
  // A coordinate whose one-sided differences disagree by more than this (relative) sits on a kink
  // (a ReLU or clip boundary within `step`); it is skipped, and at most max_kink_fraction may be.
  double kink_rtol = 1e-3;
  double max_kink_fraction = 0.02;
};

struct GradCheckResult {
  int checked = 0;
  int kinks = 0;
  int nonzero = 0;        // coordinates with a non-zero analytic gradient
  int bit_identical = 0;  // ... whose numeric gradient has exactly the same bits
  double max_abs_analytic = 0;
  double max_error = 0;  // largest |analytic - numeric| / (atol + rtol * scale)
};

// Checks analytic[i] against the central difference of f at coordinates `indices` of x (x is
// restored afterwards). Records gtest failures naming `what` and the coordinate.
inline GradCheckResult CheckGradient(const std::string& what,
                                     const std::function<double(const std::vector<double>&)>& f,
                                     std::vector<double> x, const std::vector<double>& analytic,
                                     const std::vector<int64_t>& indices,
                                     const GradCheckOptions& opt = {}) {
  GradCheckResult r;
  EXPECT_EQ(x.size(), analytic.size()) << what;
  const double f0 = f(x);
  for (int64_t i : indices) {
    const double xi = x[i];
    x[i] = xi + opt.step;
    const double fp = f(x);
    x[i] = xi - opt.step;
    const double fm = f(x);
    x[i] = xi;
    const double numeric = (fp - fm) / (2 * opt.step);
    const double forward = (fp - f0) / opt.step;
    const double backward = (f0 - fm) / opt.step;
    const double one_sided_scale = std::max({std::abs(forward), std::abs(backward), 1e-6});
    if (std::abs(forward - backward) > opt.kink_rtol * one_sided_scale + 1e3 * opt.atol) {
      ++r.kinks;
      continue;
    }
    ++r.checked;
    const double a = analytic[i];
    r.max_abs_analytic = std::max(r.max_abs_analytic, std::abs(a));
    if (a != 0) {
      ++r.nonzero;
      if (a == numeric) ++r.bit_identical;
    }
    const double tol = opt.atol + opt.rtol * std::max(std::abs(a), std::abs(numeric));
    r.max_error = std::max(r.max_error, std::abs(a - numeric) / tol);
    EXPECT_LE(std::abs(a - numeric), tol)
        << what << ": coordinate " << i << " analytic " << a << " numeric " << numeric;
  }
  EXPECT_GT(r.max_abs_analytic, 0.0) << what << ": the analytic gradient is zero";
  EXPECT_LT(2 * r.bit_identical, std::max(r.nonzero, 1))
      << what << ": analytic and numeric gradients are bit-identical";
  EXPECT_LE(r.kinks, opt.max_kink_fraction * static_cast<double>(indices.size()) + 1)
      << what << ": too many coordinates on kinks";
  EXPECT_GT(r.checked, 0) << what;
  return r;
}

inline std::vector<int64_t> AllIndices(int64_t n) {
  std::vector<int64_t> v(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) v[static_cast<size_t>(i)] = i;
  return v;
}

}  // namespace avdrl::testing

#endif  // AVDRL_TESTS_COMMON_NN_GRAD_CHECK_H_
