// Small statistics for the evaluator: means with t-based confidence intervals (on the logit scale
// for means of ratios in [0, 1]), Wilson intervals for rates, Pearson correlation and a 2D
// histogram with explicitly defined bin edges.
//
// Everything here is a pure function or a plain value type; thread-compatible.
#ifndef AVDRL_EVALUATOR_STATS_H_
#define AVDRL_EVALUATOR_STATS_H_

#include <cstdint>
#include <vector>

#include "absl/types/span.h"

namespace avdrl::evaluator {

// The confidence level of every interval the evaluator reports.
inline constexpr double kConfidenceLevel = 0.95;

// Quantile of Student's t distribution with `df` degrees of freedom: the t with P(T <= t) = p.
// Computed from the regularised incomplete beta function (continued fraction) by bisection, to
// about 1e-12 relative. REQUIRES: 0 < p < 1, df > 0.
double StudentTQuantile(double p, double df);

// P(T <= t) for Student's t with `df` degrees of freedom. REQUIRES: df > 0.
double StudentTCdf(double t, double df);

// A sample mean with its two-sided interval at `level`.
struct MeanCi {
  int n = 0;
  double mean = 0;  // NaN when n == 0
  double sd = 0;    // sample standard deviation (n - 1 denominator); 0 when n < 2
  double lo = 0;    // interval; NaN when n < 2 (no spread to estimate)
  double hi = 0;
};

// mean +- t_{(1+level)/2, n-1} sd / sqrt(n). Non-finite values are not allowed (REQUIRES).
MeanCi MeanConfidenceInterval(absl::Span<const double> x, double level = kConfidenceLevel);

// The mean of values in [0, 1] (per-episode ratios, e.g. the fraction of steps with TTC < 1 s)
// with an interval that stays inside [0, 1], where mean +- t sd / sqrt(n) can leave it (a few
// episodes with a high ratio among many at 0 put the low end below 0). The method: a Student-t
// interval on the logit scale with the delta-method standard error, mapped back,
//   lo, hi = expit(logit(m) -+ t_{(1+level)/2, n-1} * (sd / sqrt(n)) / (m (1 - m))),
// with m and sd the sample mean and standard deviation (as MeanConfidenceInterval reports them),
// logit(p) = log(p / (1 - p)) and expit its inverse. Deterministic; lo < m < hi for 0 < m < 1 and
// sd > 0. A mean of 0 or 1 means every value equals it: the interval is that point (as the t
// interval's). NaN bounds when n < 2. REQUIRES: every value in [0, 1].
MeanCi RatioMeanConfidenceInterval(absl::Span<const double> x, double level = kConfidenceLevel);

// A proportion of successes with the Wilson score interval at `level` (sensible at 0 and 1, where
// a t interval collapses to a point). `mean` is the proportion; sd the binomial sqrt(p (1 - p)).
MeanCi WilsonInterval(int successes, int n, double level = kConfidenceLevel);

// Pearson's correlation coefficient of paired samples; NaN when there are fewer than 2 pairs or
// either sample is constant. REQUIRES: x.size() == y.size().
double PearsonCorrelation(absl::Span<const double> x, absl::Span<const double> y);

// Pearson's correlation accumulated one pair at a time (Welford's co-moment updates, stable for
// long streams); Value() equals PearsonCorrelation on the same pairs up to rounding.
class RunningCorrelation {
 public:
  void Add(double x, double y);
  int64_t n() const { return n_; }
  double Value() const;  // NaN as PearsonCorrelation

 private:
  int64_t n_ = 0;
  double mean_x_ = 0, mean_y_ = 0;
  double m2x_ = 0, m2y_ = 0, cxy_ = 0;
};

// A 2D histogram over [x_lo, x_hi] x [y_lo, y_hi] with nx x ny equal bins. Bin i on x covers
// [edge_x(i), edge_x(i+1)) with edge_x(i) = x_lo + (x_hi - x_lo) * i / nx; the last bin is closed
// on the right, so x_hi itself falls in bin nx - 1. Points outside (or NaN) are counted apart.
class Histogram2D {
 public:
  // REQUIRES: nx, ny >= 1, x_lo < x_hi, y_lo < y_hi.
  Histogram2D(int nx, double x_lo, double x_hi, int ny, double y_lo, double y_hi);

  void Add(double x, double y);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double EdgeX(int i) const { return x_lo_ + (x_hi_ - x_lo_) * i / nx_; }
  double EdgeY(int j) const { return y_lo_ + (y_hi_ - y_lo_) * j / ny_; }
  int64_t count(int ix, int iy) const { return counts_[static_cast<size_t>(ix) * ny_ + iy]; }
  int64_t total() const { return total_; }       // points inside the range
  int64_t outside() const { return outside_; }   // points outside the range or NaN

  // The bin of a value on one axis, or -1 when outside. Exposed for tests.
  int BinX(double x) const { return Bin(x, nx_, x_lo_, x_hi_); }
  int BinY(double y) const { return Bin(y, ny_, y_lo_, y_hi_); }

 private:
  static int Bin(double v, int n, double lo, double hi);

  int nx_, ny_;
  double x_lo_, x_hi_, y_lo_, y_hi_;
  std::vector<int64_t> counts_;  // (nx x ny), row-major: counts_[ix * ny + iy]
  int64_t total_ = 0;
  int64_t outside_ = 0;
};

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_STATS_H_
