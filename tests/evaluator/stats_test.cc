#include "evaluator/stats.h"

#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace avdrl::evaluator {
namespace {

TEST(StudentT, QuantilesMatchTables) {
  // Two-sided 95% critical values (any statistics table / scipy.stats.t.ppf(0.975, df)).
  EXPECT_NEAR(StudentTQuantile(0.975, 1), 12.706204736174698, 1e-9);
  EXPECT_NEAR(StudentTQuantile(0.975, 2), 4.302652729749464, 1e-10);
  EXPECT_NEAR(StudentTQuantile(0.975, 10), 2.2281388519862744, 1e-10);
  EXPECT_NEAR(StudentTQuantile(0.975, 99), 1.9842169515086827, 1e-10);
  EXPECT_NEAR(StudentTQuantile(0.995, 5), 4.032142983557536, 1e-9);
  EXPECT_NEAR(StudentTQuantile(0.025, 10), -2.2281388519862744, 1e-10);
  EXPECT_EQ(StudentTQuantile(0.5, 7), 0.0);
  // Large df tends to the normal quantile 1.959963984540054.
  EXPECT_NEAR(StudentTQuantile(0.975, 1e6), 1.959963984540054, 1e-5);
}

TEST(StudentT, CdfInvertsQuantile) {
  for (double df : {1.0, 3.0, 30.0}) {
    for (double p : {0.6, 0.9, 0.975, 0.999}) {
      EXPECT_NEAR(StudentTCdf(StudentTQuantile(p, df), df), p, 1e-12) << df << " " << p;
    }
  }
  EXPECT_NEAR(StudentTCdf(0, 4), 0.5, 1e-15);
}

TEST(MeanCi, MatchesNaiveFormula) {
  const std::vector<double> x = {1.0, 2.5, 3.0, 4.5, 10.0};
  double mean = 0;
  for (double v : x) mean += v;
  mean /= x.size();
  double ss = 0;
  for (double v : x) ss += (v - mean) * (v - mean);
  const double sd = std::sqrt(ss / (x.size() - 1));
  const double half = 2.7764451051977987 * sd / std::sqrt(5.0);  // t_{0.975, 4}
  const MeanCi c = MeanConfidenceInterval(x);
  EXPECT_EQ(c.n, 5);
  EXPECT_DOUBLE_EQ(c.mean, mean);
  EXPECT_NEAR(c.sd, sd, 1e-14);
  EXPECT_NEAR(c.lo, mean - half, 1e-9);
  EXPECT_NEAR(c.hi, mean + half, 1e-9);
}

TEST(MeanCi, DegenerateSamples) {
  const MeanCi empty = MeanConfidenceInterval({});
  EXPECT_EQ(empty.n, 0);
  EXPECT_TRUE(std::isnan(empty.mean));
  const MeanCi one = MeanConfidenceInterval(std::vector<double>{3.0});
  EXPECT_EQ(one.mean, 3.0);
  EXPECT_TRUE(std::isnan(one.lo));
  const MeanCi constant = MeanConfidenceInterval(std::vector<double>{2.0, 2.0, 2.0});
  EXPECT_EQ(constant.lo, 2.0);
  EXPECT_EQ(constant.hi, 2.0);
}

TEST(RatioMeanCi, StaysInsideZeroOneWhereTheTIntervalGoesBelowZero) {
  // Per-episode ratios: three episodes at 0, one at 0.1. By hand: mean m = 0.025, sd = 0.05 (the
  // deviations -0.025 x 3 and 0.075: (3 * 0.000625 + 0.005625) / 3 = 0.0025), se = sd / 2 = 0.025.
  const std::vector<double> x = {0.0, 0.0, 0.0, 0.1};
  const double t3 = 3.182446305284263;  // t_{0.975, 3} (tables)
  // The plain t interval: 0.025 -+ t3 * 0.025 = [-0.0546, 0.1046], below 0.
  const MeanCi t = MeanConfidenceInterval(x);
  EXPECT_NEAR(t.lo, 0.025 - t3 * 0.025, 1e-9);
  EXPECT_LT(t.lo, 0.0);
  // On the logit scale: logit(0.025) = log(1 / 39); se = 0.025 / (0.025 * 0.975) = 1 / 0.975;
  // half width t3 / 0.975 = 3.264047492599244; back: 1 / (1 + 39 e^(+-half)).
  const MeanCi r = RatioMeanConfidenceInterval(x);
  EXPECT_EQ(r.n, 4);
  EXPECT_DOUBLE_EQ(r.mean, 0.025);
  EXPECT_NEAR(r.sd, 0.05, 1e-15);
  EXPECT_NEAR(r.lo, 1 / (1 + 39 * std::exp(t3 / 0.975)), 1e-12);
  EXPECT_NEAR(r.hi, 1 / (1 + 39 * std::exp(-t3 / 0.975)), 1e-12);
  EXPECT_NEAR(r.lo, 0.0009793818012111956, 1e-12);
  EXPECT_NEAR(r.hi, 0.40142907531747285, 1e-9);
  EXPECT_GT(r.lo, 0.0);
  EXPECT_LT(r.hi, 1.0);

  // Near 1 the same holds from above (mirror image: 1 - x).
  const MeanCi high = RatioMeanConfidenceInterval(std::vector<double>{1.0, 1.0, 1.0, 0.9});
  EXPECT_NEAR(high.lo, 1 - r.hi, 1e-12);
  EXPECT_NEAR(high.hi, 1 - r.lo, 1e-12);
  EXPECT_LT(high.hi, 1.0);
  EXPECT_GT(MeanConfidenceInterval(std::vector<double>{1.0, 1.0, 1.0, 0.9}).hi, 1.0);
}

TEST(RatioMeanCi, FiveEpisodesByHand) {
  // 0.2, 0.5, 0.05, 0, 0: m = 0.15, sd = sqrt(0.18 / 4) = 0.21213203435596423, t_{0.975, 4} =
  // 2.7764451051977987. The t interval starts at -0.1134; the logit one at 0.02187.
  const std::vector<double> x = {0.2, 0.5, 0.05, 0.0, 0.0};
  const double t4 = 2.7764451051977987, m = 0.15, sd = std::sqrt(0.18 / 4);
  const double half = t4 * sd / std::sqrt(5.0) / (m * (1 - m));
  const MeanCi r = RatioMeanConfidenceInterval(x);
  EXPECT_NEAR(r.sd, sd, 1e-15);
  EXPECT_NEAR(r.lo, 1 / (1 + std::exp(-(std::log(m / (1 - m)) - half))), 1e-12);
  EXPECT_NEAR(r.hi, 1 / (1 + std::exp(-(std::log(m / (1 - m)) + half))), 1e-12);
  EXPECT_NEAR(r.lo, 0.021871479221517644, 1e-9);
  EXPECT_NEAR(r.hi, 0.5820648262462614, 1e-9);
  EXPECT_LT(MeanConfidenceInterval(x).lo, 0.0);
}

TEST(RatioMeanCi, DegenerateSamples) {
  const MeanCi empty = RatioMeanConfidenceInterval({});
  EXPECT_EQ(empty.n, 0);
  EXPECT_TRUE(std::isnan(empty.mean));
  const MeanCi one = RatioMeanConfidenceInterval(std::vector<double>{0.3});
  EXPECT_EQ(one.mean, 0.3);
  EXPECT_TRUE(std::isnan(one.lo));
  EXPECT_TRUE(std::isnan(one.hi));
  const MeanCi zeros = RatioMeanConfidenceInterval(std::vector<double>{0.0, 0.0, 0.0});
  EXPECT_EQ(zeros.mean, 0.0);
  EXPECT_EQ(zeros.lo, 0.0);
  EXPECT_EQ(zeros.hi, 0.0);
  const MeanCi ones = RatioMeanConfidenceInterval(std::vector<double>{1.0, 1.0});
  EXPECT_EQ(ones.lo, 1.0);
  EXPECT_EQ(ones.hi, 1.0);
  const MeanCi constant = RatioMeanConfidenceInterval(std::vector<double>{0.25, 0.25, 0.25});
  EXPECT_EQ(constant.lo, 0.25);
  EXPECT_EQ(constant.hi, 0.25);
}

TEST(Wilson, KnownIntervals) {
  // 0 of 100: [0, 0.0370] (Wilson, z = 1.96); 50 of 100: [0.4038, 0.5962].
  const MeanCi zero = WilsonInterval(0, 100);
  EXPECT_EQ(zero.mean, 0.0);
  EXPECT_EQ(zero.lo, 0.0);
  EXPECT_NEAR(zero.hi, 0.036995, 1e-5);
  const MeanCi half = WilsonInterval(50, 100);
  EXPECT_NEAR(half.lo, 0.403832, 1e-5);
  EXPECT_NEAR(half.hi, 0.596168, 1e-5);
}

TEST(Pearson, MatchesNaiveAndRunning) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> x, y;
  RunningCorrelation running;
  for (int i = 0; i < 500; ++i) {
    x.push_back(100 + n(rng));           // a large offset tests the running version's stability
    y.push_back(0.3 * x.back() + n(rng));
    running.Add(x.back(), y.back());
  }
  // Naive two-pass reference in long double.
  long double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= x.size();
  my /= y.size();
  long double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  const double ref = static_cast<double>(sxy / std::sqrt(sxx * syy));
  EXPECT_GT(std::fabs(ref), 0.1);
  EXPECT_NEAR(PearsonCorrelation(x, y), ref, 1e-12);
  EXPECT_NEAR(running.Value(), ref, 1e-10);
  EXPECT_EQ(running.n(), 500);
}

TEST(Pearson, UndefinedCases) {
  EXPECT_TRUE(std::isnan(PearsonCorrelation(std::vector<double>{1.0}, std::vector<double>{2.0})));
  EXPECT_TRUE(std::isnan(PearsonCorrelation(std::vector<double>{1, 1, 1}, std::vector<double>{1, 2, 3})));
  RunningCorrelation r;
  r.Add(1, 1);
  r.Add(1, 2);
  EXPECT_TRUE(std::isnan(r.Value()));
}

// The naive reference: test every bin's [lo, hi) (the last closed) with the header's edge formula.
int NaiveBin(double v, int n, double lo, double hi) {
  for (int i = 0; i < n; ++i) {
    const double a = lo + (hi - lo) * i / n, b = lo + (hi - lo) * (i + 1) / n;
    if (v >= a && (v < b || (i == n - 1 && v <= b))) return i;
  }
  return -1;
}

TEST(Histogram2D, BinningMatchesNaiveLoop) {
  const int nx = 7, ny = 13;
  const double xlo = -0.3, xhi = 1.1, ylo = 0, yhi = 1;
  Histogram2D h(nx, xlo, xhi, ny, ylo, yhi);
  std::vector<int64_t> naive(nx * ny, 0);
  int64_t outside = 0;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> ux(-0.5, 1.3), uy(-0.1, 1.1);
  std::vector<std::pair<double, double>> pts;
  for (int i = 0; i < 5000; ++i) pts.emplace_back(ux(rng), uy(rng));
  // Values exactly on every edge, and the range ends.
  for (int i = 0; i <= nx; ++i) pts.emplace_back(xlo + (xhi - xlo) * i / nx, 0.5);
  for (int j = 0; j <= ny; ++j) pts.emplace_back(0.5, ylo + (yhi - ylo) * j / ny);
  pts.emplace_back(std::nan(""), 0.5);
  for (const auto& [x, y] : pts) {
    h.Add(x, y);
    const int ix = NaiveBin(x, nx, xlo, xhi), iy = NaiveBin(y, ny, ylo, yhi);
    EXPECT_EQ(h.BinX(x), ix) << x;
    EXPECT_EQ(h.BinY(y), iy) << y;
    if (ix < 0 || iy < 0) {
      ++outside;
    } else {
      ++naive[ix * ny + iy];
    }
  }
  int64_t total = 0;
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      EXPECT_EQ(h.count(i, j), naive[i * ny + j]) << i << "," << j;
      total += naive[i * ny + j];
    }
  }
  EXPECT_EQ(h.total(), total);
  EXPECT_EQ(h.outside(), outside);
  EXPECT_GT(outside, 0);
  EXPECT_EQ(h.BinX(xhi), nx - 1);  // the right end belongs to the last bin
  EXPECT_EQ(h.BinX(xlo), 0);
}

}  // namespace
}  // namespace avdrl::evaluator
