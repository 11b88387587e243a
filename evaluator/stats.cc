#include "evaluator/stats.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace avdrl::evaluator {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Lentz's continued fraction: iteration cap and convergence threshold (Numerical Recipes 6.4).
constexpr int kMaxBetaIterations = 500;
constexpr double kBetaEps = 1e-15;
constexpr double kBetaTiny = 1e-300;
// Bisection steps for the t quantile: the bracket halves each time, 200 is far past double precision.
constexpr int kQuantileIterations = 200;

// Continued fraction of the incomplete beta function (Numerical Recipes betacf).
double BetaContinuedFraction(double a, double b, double x) {
  const double qab = a + b, qap = a + 1, qam = a - 1;
  double c = 1, d = 1 - qab * x / qap;
  if (std::fabs(d) < kBetaTiny) d = kBetaTiny;
  d = 1 / d;
  double h = d;
  for (int m = 1; m <= kMaxBetaIterations; ++m) {
    const int m2 = 2 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1 + aa * d;
    if (std::fabs(d) < kBetaTiny) d = kBetaTiny;
    c = 1 + aa / c;
    if (std::fabs(c) < kBetaTiny) c = kBetaTiny;
    d = 1 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1 + aa * d;
    if (std::fabs(d) < kBetaTiny) d = kBetaTiny;
    c = 1 + aa / c;
    if (std::fabs(c) < kBetaTiny) c = kBetaTiny;
    d = 1 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1) < kBetaEps) break;
  }
  return h;
}

// The regularised incomplete beta function I_x(a, b).
double RegularisedBeta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  const double front = std::exp(log_front);
  if (x < (a + 1) / (a + b + 2)) return front * BetaContinuedFraction(a, b, x) / a;
  return 1 - front * BetaContinuedFraction(b, a, 1 - x) / b;
}

// The standard normal quantile (for the Wilson interval), by bisection on the CDF. REQUIRES p > 0.5.
double NormalQuantile(double p) {
  double lo = 0, hi = 40;
  for (int i = 0; i < kQuantileIterations; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (mid == lo || mid == hi) break;
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double StudentTCdf(double t, double df) {
  assert(df > 0);
  if (std::isnan(t)) return kNaN;
  if (std::isinf(t)) return t > 0 ? 1 : 0;
  const double x = df / (df + t * t);
  const double tail = 0.5 * RegularisedBeta(df / 2, 0.5, x);
  return t > 0 ? 1 - tail : tail;
}

double StudentTQuantile(double p, double df) {
  assert(p > 0 && p < 1 && df > 0);
  if (p == 0.5) return 0;
  if (p < 0.5) return -StudentTQuantile(1 - p, df);
  double lo = 0, hi = 1;
  while (StudentTCdf(hi, df) < p) hi *= 2;
  for (int i = 0; i < kQuantileIterations && hi - lo > 0; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (mid == lo || mid == hi) break;
    (StudentTCdf(mid, df) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

MeanCi MeanConfidenceInterval(absl::Span<const double> x, double level) {
  MeanCi r;
  r.n = static_cast<int>(x.size());
  if (r.n == 0) {
    r.mean = r.lo = r.hi = kNaN;
    return r;
  }
  double sum = 0;
  for (double v : x) sum += v;
  r.mean = sum / r.n;
  if (r.n < 2) {
    r.lo = r.hi = kNaN;
    return r;
  }
  double ss = 0;
  for (double v : x) ss += (v - r.mean) * (v - r.mean);
  r.sd = std::sqrt(ss / (r.n - 1));
  const double half = StudentTQuantile(0.5 + level / 2, r.n - 1) * r.sd / std::sqrt(r.n);
  r.lo = r.mean - half;
  r.hi = r.mean + half;
  return r;
}

MeanCi RatioMeanConfidenceInterval(absl::Span<const double> x, double level) {
  // The t interval gives the mean and sd (and NaN bounds for n < 2); only the bounds change.
  MeanCi r = MeanConfidenceInterval(x, level);
  if (r.n < 2) return r;
  const double m = r.mean;
  assert(m >= 0 && m <= 1);
  if (m <= 0 || m >= 1 || r.sd == 0) {
    r.lo = r.hi = m;  // every value is m
    return r;
  }
  // Delta method: se(logit(m)) = se(m) / (m (1 - m)).
  const double se_logit = r.sd / std::sqrt(static_cast<double>(r.n)) / (m * (1 - m));
  const double half = StudentTQuantile(0.5 + level / 2, r.n - 1) * se_logit;
  const double centre = std::log(m / (1 - m));
  auto expit = [](double z) { return 1 / (1 + std::exp(-z)); };
  r.lo = expit(centre - half);
  r.hi = expit(centre + half);
  return r;
}

MeanCi WilsonInterval(int successes, int n, double level) {
  MeanCi r;
  r.n = n;
  if (n == 0) {
    r.mean = r.lo = r.hi = kNaN;
    return r;
  }
  const double p = static_cast<double>(successes) / n;
  const double z = NormalQuantile(0.5 + level / 2);
  const double z2n = z * z / n;
  const double centre = (p + z2n / 2) / (1 + z2n);
  const double half = z * std::sqrt(p * (1 - p) / n + z2n / (4.0 * n)) / (1 + z2n);
  r.mean = p;
  r.sd = std::sqrt(p * (1 - p));
  r.lo = std::max(0.0, centre - half);
  r.hi = std::min(1.0, centre + half);
  return r;
}

double PearsonCorrelation(absl::Span<const double> x, absl::Span<const double> y) {
  assert(x.size() == y.size());
  const size_t n = x.size();
  if (n < 2) return kNaN;
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= n;
  my /= n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (sxx <= 0 || syy <= 0) return kNaN;
  return std::clamp(sxy / std::sqrt(sxx * syy), -1.0, 1.0);
}

void RunningCorrelation::Add(double x, double y) {
  ++n_;
  const double dx = x - mean_x_;
  mean_x_ += dx / n_;
  const double dy = y - mean_y_;
  mean_y_ += dy / n_;
  m2x_ += dx * (x - mean_x_);
  m2y_ += dy * (y - mean_y_);
  cxy_ += dx * (y - mean_y_);
}

double RunningCorrelation::Value() const {
  if (n_ < 2 || m2x_ <= 0 || m2y_ <= 0) return kNaN;
  return std::clamp(cxy_ / std::sqrt(m2x_ * m2y_), -1.0, 1.0);
}

Histogram2D::Histogram2D(int nx, double x_lo, double x_hi, int ny, double y_lo, double y_hi)
    : nx_(nx), ny_(ny), x_lo_(x_lo), x_hi_(x_hi), y_lo_(y_lo), y_hi_(y_hi),
      counts_(static_cast<size_t>(nx) * ny, 0) {
  assert(nx >= 1 && ny >= 1 && x_lo < x_hi && y_lo < y_hi);
}

int Histogram2D::Bin(double v, int n, double lo, double hi) {
  if (!(v >= lo && v <= hi)) return -1;  // also NaN
  auto edge = [&](int i) { return lo + (hi - lo) * i / n; };
  // A first guess by division, then corrected against the same edge formula the header states, so
  // a value exactly on a rounded edge lands where the edges say.
  int i = std::clamp(static_cast<int>((v - lo) / (hi - lo) * n), 0, n - 1);
  while (i > 0 && v < edge(i)) --i;
  while (i < n - 1 && v >= edge(i + 1)) ++i;
  return i;
}

void Histogram2D::Add(double x, double y) {
  const int ix = BinX(x), iy = BinY(y);
  if (ix < 0 || iy < 0) {
    ++outside_;
    return;
  }
  ++counts_[static_cast<size_t>(ix) * ny_ + iy];
  ++total_;
}

}  // namespace avdrl::evaluator
