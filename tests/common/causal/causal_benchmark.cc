// Timing of ICD and TS-ICD on the sizes the evaluation uses:
//   bench/causal_benchmark --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <cmath>
#include <random>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/causal/ci_test.h"
#include "common/causal/correlation.h"
#include "common/causal/icd.h"
#include "common/causal/ts_icd.h"

namespace avdrl::causal {
namespace {

constexpr double kAlpha = 0.01;
constexpr std::uint64_t kSeed = 2024;

// A 7 x T attention-like matrix: softmax rows whose logits mix earlier rows (vehicles that attend
// alike), as CLEANN's input.
Eigen::MatrixXd AttentionLike(int samples, std::uint64_t seed) {
  constexpr int kVehicles = 7;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd logits(kVehicles, samples);
  for (int i = 0; i < kVehicles; ++i) {
    for (int s = 0; s < samples; ++s) logits(i, s) = 1.5 * normal(rng);
    if (i > 0) logits.row(i) += 0.8 * logits.row(i - 1);
    if (i > 2) logits.row(i) += 0.5 * logits.row(i - 3);
  }
  Eigen::MatrixXd a(kVehicles, samples);
  for (int i = 0; i < kVehicles; ++i) {
    double sum = 0.0;
    for (int s = 0; s < samples; ++s) sum += std::exp(logits(i, s));
    for (int s = 0; s < samples; ++s) a(i, s) = std::exp(logits(i, s)) / sum;
  }
  return a;
}

// Samples of a random DAG over `p` nodes with about two parents per node on average.
Eigen::MatrixXd SparseLinearGaussian(int p, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double edge_probability = 2.0 / (p - 1);
  std::vector<std::vector<std::pair<int, double>>> parents(p);
  for (int child = 1; child < p; ++child) {
    for (int parent = 0; parent < child; ++parent) {
      if (unit(rng) < edge_probability) {
        const double weight = (0.5 + unit(rng)) * (unit(rng) < 0.5 ? -1.0 : 1.0);
        parents[child].push_back({parent, weight});
      }
    }
  }
  Eigen::MatrixXd x(n, p);
  for (int i = 0; i < n; ++i) {
    for (int v = 0; v < p; ++v) {
      double value = normal(rng);
      for (const auto& [parent, weight] : parents[v]) value += weight * x(i, parent);
      x(i, v) = value;
    }
  }
  return x;
}

// A 7-variable SVAR(1) with sparse lagged and contemporaneous effects.
Eigen::MatrixXd SparseSvar(int steps, std::uint64_t seed) {
  constexpr int kVars = 7;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(steps + 50, kVars);
  for (int t = 1; t < steps + 50; ++t) {
    for (int v = 0; v < kVars; ++v) {
      double value = normal(rng) + 0.3 * x(t - 1, v);
      if (v % 2 == 1) value += 0.5 * x(t, v - 1);  // contemporaneous effects within pairs
      value += 0.3 * x(t - 1, (v + 3) % kVars);    // a lagged cross effect
      x(t, v) = value;
    }
  }
  return x.bottomRows(steps);
}

void BM_IcdAttention7(benchmark::State& state) {
  const Eigen::MatrixXd attention = AttentionLike(200, kSeed);
  constexpr int kSamples = 200;
  for (auto _ : state) {
    absl::StatusOr<Eigen::MatrixXd> r = AttentionCorrelation(attention);
    PartialCorrelationTest ci(*r, kSamples, kAlpha);
    absl::StatusOr<IcdResult> result = RunIcd(7, &ci);
    benchmark::DoNotOptimize(result);
  }
}
BENCHMARK(BM_IcdAttention7)->Unit(benchmark::kMicrosecond);

void BM_IcdSparseGaussian(benchmark::State& state) {
  const int p = static_cast<int>(state.range(0));
  constexpr int kSamples = 2000;
  const absl::StatusOr<Eigen::MatrixXd> r = PearsonCorrelation(SparseLinearGaussian(p, kSamples, kSeed));
  std::int64_t tests = 0;
  for (auto _ : state) {
    PartialCorrelationTest ci(*r, kSamples, kAlpha);
    absl::StatusOr<IcdResult> result = RunIcd(p, &ci);
    benchmark::DoNotOptimize(result);
    tests = ci.total_tests();
  }
  state.counters["ci_tests"] = static_cast<double>(tests);
}
BENCHMARK(BM_IcdSparseGaussian)->Arg(20)->Arg(50)->Unit(benchmark::kMillisecond);

void BM_TsIcdWindow3Vars7(benchmark::State& state) {
  const Eigen::MatrixXd series = SparseSvar(2000, kSeed);
  constexpr int kWindow = 3;
  std::int64_t tests = 0;
  for (auto _ : state) {
    absl::StatusOr<Eigen::MatrixXd> unrolled = UnrollTimeSeries(series, kWindow);
    absl::StatusOr<Eigen::MatrixXd> r = PearsonCorrelation(*unrolled);
    PartialCorrelationTest ci(*r, unrolled->rows(), kAlpha);
    absl::StatusOr<IcdResult> result = RunTsIcd(7, kWindow, &ci);
    benchmark::DoNotOptimize(result);
    tests = ci.total_tests();
  }
  state.counters["ci_tests"] = static_cast<double>(tests);
}
BENCHMARK(BM_TsIcdWindow3Vars7)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace avdrl::causal

BENCHMARK_MAIN();
