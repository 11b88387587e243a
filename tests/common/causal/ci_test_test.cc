// The partial-correlation CI test against independent computations: partial correlation as the
// correlation of least-squares residuals, and p-values from scipy (golden values).
#include "common/causal/ci_test.h"

#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "common/causal/correlation.h"
#include "common/causal/dsep_oracle.h"

namespace avdrl::causal {
namespace {

constexpr std::uint64_t kSeed = 20240317;

// Samples of a linear-Gaussian model over 5 variables: x0, x1 ~ N(0, 1), x2 = x0 + x1 + e,
// x3 = 0.5 x2 + e, x4 = -0.7 x0 + 0.3 x3 + e.
Eigen::MatrixXd SimulatedData(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd x(n, 5);
  for (int i = 0; i < n; ++i) {
    x(i, 0) = normal(rng);
    x(i, 1) = normal(rng);
    x(i, 2) = x(i, 0) + x(i, 1) + normal(rng);
    x(i, 3) = 0.5 * x(i, 2) + normal(rng);
    x(i, 4) = -0.7 * x(i, 0) + 0.3 * x(i, 3) + normal(rng);
  }
  return x;
}

using Vector = std::vector<double>;

double Dot(const Vector& a, const Vector& b) {
  double sum = 0.0;
  for (size_t i = 0; i < a.size(); ++i) sum += a[i] * b[i];
  return sum;
}

// v -= (q . v) q
void RemoveComponent(const Vector& q, Vector* v) {
  const double c = Dot(q, *v);
  for (size_t i = 0; i < v->size(); ++i) (*v)[i] -= c * q[i];
}

Vector Column(const Eigen::MatrixXd& x, int j) {
  Vector v(x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) v[i] = x(i, j);
  return v;
}

// Residual of column `target` after least squares on a constant and the columns `given`, by
// modified Gram-Schmidt (an independent route to the partial correlation).
Vector Residual(const Eigen::MatrixXd& x, int target, const std::vector<int>& given) {
  std::vector<Vector> columns{Vector(x.rows(), 1.0)};
  for (int g : given) columns.push_back(Column(x, g));
  std::vector<Vector> basis;
  for (Vector v : columns) {
    for (const Vector& q : basis) RemoveComponent(q, &v);
    const double norm = std::sqrt(Dot(v, v));
    for (double& e : v) e /= norm;
    basis.push_back(v);
  }
  Vector r = Column(x, target);
  for (const Vector& q : basis) RemoveComponent(q, &r);
  return r;
}

double ResidualCorrelation(const Eigen::MatrixXd& x, int a, int b, const std::vector<int>& given) {
  const Vector ra = Residual(x, a, given);
  const Vector rb = Residual(x, b, given);
  return Dot(ra, rb) / std::sqrt(Dot(ra, ra) * Dot(rb, rb));
}

TEST(CausalPartialCorrelationTest, MatchesRegressionResiduals) {
  const Eigen::MatrixXd x = SimulatedData(2000, kSeed);
  absl::StatusOr<Eigen::MatrixXd> r = PearsonCorrelation(x);
  ASSERT_TRUE(r.ok());
  const std::vector<std::tuple<int, int, std::vector<int>>> cases = {
      {0, 1, {}}, {0, 4, {}}, {0, 1, {2}}, {2, 4, {3}}, {0, 3, {2}},
      {0, 1, {2, 3}}, {1, 4, {0, 3}}, {3, 4, {0, 1, 2}}, {0, 3, {1, 2, 4}}};
  for (const auto& [a, b, z] : cases) {
    absl::StatusOr<double> rho = PartialCorrelation(*r, a, b, z);
    ASSERT_TRUE(rho.ok()) << rho.status();
    const double expected = ResidualCorrelation(x, a, b, z);
    EXPECT_NE(*rho, 0.0);
    EXPECT_NEAR(*rho, expected, 1e-12) << a << " " << b << " |Z| = " << z.size();
    // The order of the conditioning set does not matter.
    std::vector<int> reversed(z.rbegin(), z.rend());
    absl::StatusOr<double> rho_reversed = PartialCorrelation(*r, a, b, reversed);
    ASSERT_TRUE(rho_reversed.ok());
    EXPECT_NEAR(*rho_reversed, *rho, 1e-14);
  }
}

// scipy: 2 * norm.sf(sqrt(n - k - 3) * |atanh(rho)|).
TEST(CausalFisherZPValueTest, GoldenValuesFromScipy) {
  struct Golden {
    double rho;
    std::int64_t n;
    int k;
    double p;
  };
  const Golden golden[] = {
      {0.1, 100, 0, 0.32306030380717987},     {-0.25, 50, 1, 0.08322123468322204},
      {0.05, 5000, 2, 0.00040513670835413886}, {0.3, 30, 4, 0.13770180739444013},
      {0.0123, 1000, 3, 0.6981558496141905},
  };
  for (const Golden& g : golden) {
    const double p = FisherZPValue(g.rho, g.n, g.k);
    // 2 (1 - Phi) loses a few ulps against 2 sf for small p, as the reference's formula does.
    EXPECT_NEAR(p / g.p, 1.0, 1e-12) << g.rho << " " << g.n;
  }
  EXPECT_EQ(FisherZPValue(0.0, 100, 0), 1.0);
  EXPECT_EQ(FisherZPValue(1.0, 100, 0), 0.0);
  EXPECT_EQ(FisherZPValue(-1.0, 100, 0), 0.0);
  // s = sqrt(997) * atanh(0.3) = 9.8 > 8.3: 1 - Phi(s) is exactly 0 in double, as in the reference.
  EXPECT_EQ(FisherZPValue(0.3, 1000, 0), 0.0);
  EXPECT_TRUE(std::isnan(FisherZPValue(std::nan(""), 100, 0)));
}

Eigen::MatrixXd Equicorrelated(int p, double rho) {
  Eigen::MatrixXd r = Eigen::MatrixXd::Constant(p, p, rho);
  r.diagonal().setOnes();
  return r;
}

TEST(CausalPartialCorrelationCiTest, IndependentIffPValueStrictlyAboveAlpha) {
  const Eigen::MatrixXd r = Equicorrelated(3, 0.1);
  const double p = FisherZPValue(0.1, 100, 0);
  PartialCorrelationTest at_p(r, 100, p);
  absl::StatusOr<bool> at = at_p.IsIndependent(0, 1, {});
  ASSERT_TRUE(at.ok());
  EXPECT_FALSE(*at);  // p > p is false
  PartialCorrelationTest below_p(r, 100, std::nextafter(p, 0.0));
  absl::StatusOr<bool> below = below_p.IsIndependent(0, 1, {});
  ASSERT_TRUE(below.ok());
  EXPECT_TRUE(*below);
}

TEST(CausalPartialCorrelationCiTest, CacheCountsEachTestOnce) {
  const Eigen::MatrixXd r = Equicorrelated(4, 0.3);
  PartialCorrelationTest ci(r, 500, 0.01);
  ASSERT_TRUE(ci.IsIndependent(0, 1, {}).ok());
  ASSERT_TRUE(ci.IsIndependent(1, 0, {}).ok());        // same pair, swapped
  ASSERT_TRUE(ci.IsIndependent(0, 1, {2}).ok());
  const int z23[] = {2, 3};
  const int z32[] = {3, 2};
  ASSERT_TRUE(ci.IsIndependent(0, 1, z23).ok());
  ASSERT_TRUE(ci.IsIndependent(1, 0, z32).ok());       // same set, other order
  ASSERT_TRUE(ci.IsIndependent(2, 3, {}).ok());
  EXPECT_EQ(ci.tests_per_size(), (std::vector<std::int64_t>{2, 1, 1}));
  EXPECT_EQ(ci.total_tests(), 4);
  ASSERT_EQ(ci.records().size(), 4u);
  EXPECT_EQ(ci.records()[2].z, (std::vector<int>{2, 3}));
  EXPECT_EQ(ci.records()[0].independent, ci.records()[0].score > 0.01);
}

TEST(CausalPartialCorrelationCiTest, ReferenceEarlyOuts) {
  // R(x, y) >= 1 with no conditioning, or R(x, z) >= 1 with one: p = 0, dependent.
  Eigen::MatrixXd r = Equicorrelated(3, 0.2);
  r(0, 1) = r(1, 0) = 1.0;
  PartialCorrelationTest ci(r, 100, 0.01);
  ASSERT_EQ(*ci.IsIndependent(0, 1, {}), false);
  const int z1[] = {1};
  ASSERT_EQ(*ci.IsIndependent(0, 2, z1), false);
  EXPECT_EQ(ci.records()[1].score, 0.0);
}

TEST(CausalPartialCorrelationCiTest, SingularSubMatrixIsAnError) {
  // Variables 2 and 3 are identical, so R({0, 1, 2, 3}) is singular.
  Eigen::MatrixXd r(4, 4);
  r << 1, .8, .5, .5,  //
      .8, 1, .5, .5,   //
      .5, .5, 1, 1,    //
      .5, .5, 1, 1;
  PartialCorrelationTest ci(r, 1000, 0.01);
  const int z[] = {2, 3};
  absl::StatusOr<bool> result = ci.IsIndependent(0, 1, z);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("singular"), std::string::npos) << result.status();
  EXPECT_EQ(ci.total_tests(), 0);  // errors are neither cached nor counted
}

TEST(CausalPartialCorrelationCiTest, TooFewSamplesForTheConditioningSetIsAnError) {
  PartialCorrelationTest ci(Equicorrelated(5, 0.3), 6, 0.01);
  const int z2[] = {2, 3};
  EXPECT_TRUE(ci.IsIndependent(0, 1, z2).ok());  // n - 2 - 3 = 1
  const int z3[] = {2, 3, 4};
  absl::StatusOr<bool> result = ci.IsIndependent(0, 1, z3);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("n = 6 samples is too small"), std::string::npos)
      << result.status();
}

TEST(CausalDSeparationOracleTest, ChainForkColliderAndDescendant) {
  // 0 -> 1 -> 2, 1 <- 3 -> 4, 2 -> 5 <- 4, 5 -> 6.
  const Dag dag(7, {{0, 1}, {1, 2}, {3, 1}, {3, 4}, {2, 5}, {4, 5}, {5, 6}});
  EXPECT_FALSE(dag.DSeparated(0, 2, {}));
  EXPECT_TRUE(dag.DSeparated(0, 2, std::vector<int>{1}));
  EXPECT_TRUE(dag.DSeparated(0, 3, {}));                     // collider at 1
  EXPECT_FALSE(dag.DSeparated(0, 3, std::vector<int>{1}));   // conditioning on the collider
  EXPECT_FALSE(dag.DSeparated(0, 3, std::vector<int>{2}));   // ... or on its descendant
  EXPECT_TRUE(dag.DSeparated(2, 4, std::vector<int>{1}));    // the fork through 3 is blocked by 1
  EXPECT_FALSE(dag.DSeparated(2, 4, std::vector<int>{6}));   // 6 descends from the collider 5
  EXPECT_TRUE(dag.DSeparated(2, 4, std::vector<int>{3}));
  DSeparationOracle oracle(dag);
  EXPECT_EQ(oracle.tests_per_size().size(), 6u);
  EXPECT_TRUE(*oracle.IsIndependent(0, 3, {}));
  EXPECT_EQ(oracle.tests_per_size()[0], 1);
}

}  // namespace
}  // namespace avdrl::causal
