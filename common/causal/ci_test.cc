#include "common/causal/ci_test.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace avdrl::causal {
namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "avdrl::causal CI test precondition failed: %s\n", what);
    std::abort();
  }
}

// scipy.special.ndtr (cephes): the standard normal CDF, switching between erf and erfc at |a| = 1.
double NormalCdf(double a) {
  const double x = a * M_SQRT1_2;
  const double z = std::fabs(x);
  if (z < M_SQRT1_2) return 0.5 + 0.5 * std::erf(x);
  const double y = 0.5 * std::erfc(z);
  return x > 0 ? 1.0 - y : y;
}

// In-place LU factorisation with partial pivoting (row swaps, first largest pivot), in the order of
// LAPACK's unblocked dgetf2, which numpy's inv reaches through dgesv. False when a pivot is exactly
// zero: the matrix is singular and numpy's inv would raise.
bool FactorLu(Eigen::MatrixXd* a, std::vector<int>* pivots) {
  Eigen::MatrixXd& m = *a;
  const int k = static_cast<int>(m.rows());
  pivots->assign(k, 0);
  for (int col = 0; col < k; ++col) {
    int pivot = col;
    for (int row = col + 1; row < k; ++row) {
      if (std::fabs(m(row, col)) > std::fabs(m(pivot, col))) pivot = row;
    }
    (*pivots)[col] = pivot;
    if (m(pivot, col) == 0.0) return false;
    if (pivot != col) {
      for (int j = 0; j < k; ++j) std::swap(m(col, j), m(pivot, j));
    }
    const double reciprocal = 1.0 / m(col, col);
    for (int row = col + 1; row < k; ++row) m(row, col) *= reciprocal;
    for (int row = col + 1; row < k; ++row) {
      for (int j = col + 1; j < k; ++j) m(row, j) -= m(row, col) * m(col, j);
    }
  }
  return true;
}

// Column `unit` of inv(A) from FactorLu's output: solves A x = e_unit.
std::vector<double> SolveLu(const Eigen::MatrixXd& lu, const std::vector<int>& pivots, int unit) {
  const int k = static_cast<int>(lu.rows());
  std::vector<double> x(k, 0.0);
  x[unit] = 1.0;
  for (int i = 0; i < k; ++i) std::swap(x[i], x[pivots[i]]);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < i; ++j) x[i] -= lu(i, j) * x[j];
  }
  for (int i = k - 1; i >= 0; --i) {
    for (int j = i + 1; j < k; ++j) x[i] -= lu(i, j) * x[j];
    x[i] /= lu(i, i);
  }
  return x;
}

}  // namespace

CiTest::CiTest(int num_vars) : num_vars_(num_vars) {
  Require(num_vars >= 1, "num_vars >= 1");
  tests_per_size_.assign(num_vars - 1, 0);
}

std::int64_t CiTest::total_tests() const {
  return std::accumulate(tests_per_size_.begin(), tests_per_size_.end(), std::int64_t{0});
}

absl::StatusOr<bool> CiTest::IsIndependent(int x, int y, absl::Span<const int> z) {
  Require(x != y && x >= 0 && y >= 0 && x < num_vars_ && y < num_vars_, "valid, distinct x and y");
  std::vector<int> sorted_z(z.begin(), z.end());
  std::sort(sorted_z.begin(), sorted_z.end());
  for (size_t i = 0; i < sorted_z.size(); ++i) {
    Require(sorted_z[i] >= 0 && sorted_z[i] < num_vars_ && sorted_z[i] != x && sorted_z[i] != y,
            "conditioning ids valid and distinct from x, y");
    Require(i == 0 || sorted_z[i] != sorted_z[i - 1], "no repeated conditioning ids");
  }
  std::vector<int> key;
  key.reserve(sorted_z.size() + 2);
  key.push_back(std::min(x, y));
  key.push_back(std::max(x, y));
  key.insert(key.end(), sorted_z.begin(), sorted_z.end());
  if (auto it = cache_.find(key); it != cache_.end()) return Decide(it->second);
  Require(sorted_z.size() < tests_per_size_.size(), "conditioning set smaller than num_vars - 1");

  // The statistic sees z in query order, as the reference's (x, y) + zz sub-matrix does.
  absl::StatusOr<double> score = ComputeScore(x, y, z);
  if (!score.ok()) return score.status();
  const bool independent = Decide(*score);
  cache_.emplace(std::move(key), *score);
  ++tests_per_size_[sorted_z.size()];
  records_.push_back({x, y, std::vector<int>(z.begin(), z.end()), *score, independent});
  return independent;
}

absl::StatusOr<double> PartialCorrelation(const Eigen::MatrixXd& r, int x, int y,
                                          absl::Span<const int> z) {
  if (z.empty()) {
    if (r(x, y) >= 1.0) return 1.0;
    return r(x, y);
  }
  if (z.size() == 1) {
    const int w = z[0];
    if (r(x, w) >= 1.0 || r(y, w) >= 1.0) return 1.0;
    // The reference's closed form, operation by operation; R(x, w) = -1 divides by zero and gives
    // an infinite or NaN value, which the p-value maps to "dependent" as the reference does.
    return (r(x, y) - r(x, w) * r(y, w)) /
           std::sqrt((1.0 - r(x, w) * r(x, w)) * (1.0 - r(y, w) * r(y, w)));
  }
  const int k = static_cast<int>(z.size()) + 2;
  std::vector<int> index{x, y};
  index.insert(index.end(), z.begin(), z.end());
  Eigen::MatrixXd sub(k, k);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) sub(i, j) = r(index[i], index[j]);
  }
  std::vector<int> pivots;
  if (!FactorLu(&sub, &pivots)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the correlation sub-matrix of variables {", absl::StrJoin(index, ", "),
        "} is singular; cannot compute the partial correlation of ", x, " and ", y, " given {",
        absl::StrJoin(z, ", "), "}"));
  }
  double inverse_columns[2][2];  // inverse_columns[c][r] = inv(sub)(r, c) for r, c in {0, 1}
  for (int c = 0; c < 2; ++c) {
    const std::vector<double> column = SolveLu(sub, pivots, c);
    inverse_columns[c][0] = column[0];
    inverse_columns[c][1] = column[1];
  }
  // P = -inv(sub); rho = P(0, 1) / sqrt(|P(0, 0) P(1, 1)|).
  const double p01 = -inverse_columns[1][0];
  const double p00 = -inverse_columns[0][0];
  const double p11 = -inverse_columns[1][1];
  const double rho = p01 / std::sqrt(std::fabs(p00 * p11));
  if (!std::isfinite(rho)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the correlation sub-matrix of variables {", absl::StrJoin(index, ", "),
        "} is numerically singular (partial correlation is not finite)"));
  }
  return rho;
}

double FisherZPValue(double rho, std::int64_t num_samples, int cond_size) {
  Require(num_samples - cond_size - 3 >= 1, "num_samples - cond_size - 3 >= 1");
  if (std::isnan(rho)) return rho;
  if (std::fabs(rho) >= 1.0) return 0.0;
  const double dof = static_cast<double>(num_samples - (cond_size + 2));
  const double fisher_z = 0.5 * std::log1p(2.0 * rho / (1.0 - rho));
  const double statistic = std::fabs(std::sqrt(dof - 1.0) * fisher_z);
  return 2.0 * (1.0 - NormalCdf(statistic));
}

PartialCorrelationTest::PartialCorrelationTest(Eigen::MatrixXd correlation,
                                               std::int64_t num_samples, double alpha)
    : CiTest(static_cast<int>(correlation.rows())),
      correlation_(std::move(correlation)),
      num_samples_(num_samples),
      alpha_(alpha) {
  Require(correlation_.rows() == correlation_.cols(), "square correlation matrix");
  Require(num_samples_ >= 1, "num_samples >= 1");
  Require(alpha_ > 0.0 && alpha_ < 1.0, "0 < alpha < 1");
}

absl::StatusOr<double> PartialCorrelationTest::ComputeScore(int x, int y,
                                                            absl::Span<const int> z) {
  const int k = static_cast<int>(z.size());
  if (num_samples_ - k - 3 < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "n = ", num_samples_, " samples is too small for a test with ", k,
        " conditioning variables (Fisher's z needs n >= ", k + 4, ")"));
  }
  absl::StatusOr<double> rho = PartialCorrelation(correlation_, x, y, z);
  if (!rho.ok()) return rho.status();
  return FisherZPValue(*rho, num_samples_, k);
}

}  // namespace avdrl::causal
