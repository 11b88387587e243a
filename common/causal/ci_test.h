// Conditional-independence (CI) tests with a result cache and per-size test counters.
//
// CiTest is the interface ICD queries: IsIndependent(x, y, Z). The base class owns the bookkeeping
// (cache, counters, the record of computed tests); a subclass fills in ComputeScore and Decide. As in
// causality-lab with `use_cache=True`, a query whose (unordered pair, sorted Z) was computed before
// is answered from the cache and not counted again.
//
// PartialCorrelationTest is causality-lab's `CondIndepParCorr`: partial correlation from a
// correlation matrix, Fisher's z, and "independent" iff p-value > alpha (strictly).
//
// Thread safety: none; one test object per learner.
#ifndef AVDRL_COMMON_CAUSAL_CI_TEST_H_
#define AVDRL_COMMON_CAUSAL_CI_TEST_H_

#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"

namespace avdrl::causal {

// One computed (not cached) test.
struct CiRecord {
  int x;
  int y;
  std::vector<int> z;  // as queried
  double score;        // the p-value for statistical tests; 1 (separated) or 0 for oracles
  bool independent;
};

class CiTest {
 public:
  // `num_vars` variables; the counters have num_vars - 1 entries (conditioning-set sizes 0..n-2),
  // as causality-lab's test_counter. REQUIRES: num_vars >= 1.
  explicit CiTest(int num_vars);
  virtual ~CiTest() = default;
  CiTest(const CiTest&) = delete;
  CiTest& operator=(const CiTest&) = delete;

  int num_vars() const { return num_vars_; }

  // Is x independent of y given z? Errors come from ComputeScore (bad input data) and are not
  // cached. REQUIRES: x != y, all ids in [0, num_vars), x and y not in z, no repeats in z.
  absl::StatusOr<bool> IsIndependent(int x, int y, absl::Span<const int> z);

  // Number of computed tests per conditioning-set size (length num_vars - 1).
  const std::vector<std::int64_t>& tests_per_size() const { return tests_per_size_; }
  std::int64_t total_tests() const;

  // The computed tests in the order they were computed.
  const std::vector<CiRecord>& records() const { return records_; }

 protected:
  // The test's score for (x, y | z), with x, y and z in query order (the order matters only in the
  // last bits of a floating-point statistic).
  virtual absl::StatusOr<double> ComputeScore(int x, int y, absl::Span<const int> z) = 0;
  // The decision for a score.
  virtual bool Decide(double score) const = 0;

 private:
  int num_vars_;
  std::vector<std::int64_t> tests_per_size_;
  std::vector<CiRecord> records_;
  // Key: min(x, y), max(x, y), then sorted z.
  absl::flat_hash_map<std::vector<int>, double> cache_;
};

// Partial correlation of x and y given z from a correlation matrix, the reference's formulas: the
// closed forms for |z| = 0 and |z| = 1, and -inv(R[(x, y, z), (x, y, z)]) above. Returns the
// reference's early-outs as exact values: +1 when R(x, y) >= 1 (|z| = 0) or R(x, z) >= 1 or
// R(y, z) >= 1 (|z| = 1). InvalidArgument when the sub-matrix for |z| >= 2 is singular (an exactly
// zero pivot, where numpy's inv raises) or the result is not finite.
// REQUIRES: valid, distinct ids.
absl::StatusOr<double> PartialCorrelation(const Eigen::MatrixXd& correlation, int x, int y,
                                          absl::Span<const int> z);

// Two-sided p-value of H0 "rho = 0" from Fisher's z: s = sqrt(n - k - 3) * |atanh(rho)|,
// p = 2 (1 - Phi(s)), with Phi computed as scipy's ndtr does (so p underflows to exactly 0 for
// s above about 8.3). Returns 0 when |rho| >= 1 and NaN when rho is NaN.
// REQUIRES: num_samples - cond_size - 3 >= 1.
double FisherZPValue(double rho, std::int64_t num_samples, int cond_size);

class PartialCorrelationTest : public CiTest {
 public:
  // REQUIRES: `correlation` has been validated (see ValidateCorrelationMatrix in correlation.h),
  // num_samples >= 1, 0 < alpha < 1.
  PartialCorrelationTest(Eigen::MatrixXd correlation, std::int64_t num_samples, double alpha);

  double alpha() const { return alpha_; }
  std::int64_t num_samples() const { return num_samples_; }
  const Eigen::MatrixXd& correlation() const { return correlation_; }

 protected:
  // InvalidArgument when n is too small for |z| (n - |z| - 3 < 1) or the sub-matrix is singular.
  absl::StatusOr<double> ComputeScore(int x, int y, absl::Span<const int> z) override;
  bool Decide(double p_value) const override { return p_value > alpha_; }

 private:
  const Eigen::MatrixXd correlation_;  // (p x p), used exactly as given (not symmetrised)
  const std::int64_t num_samples_;
  const double alpha_;
};

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_CI_TEST_H_
