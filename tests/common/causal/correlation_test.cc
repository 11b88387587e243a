#include "common/causal/correlation.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"

namespace avdrl::causal {
namespace {

constexpr std::uint64_t kSeed = 7;

Eigen::MatrixXd RandomData(int n, int p, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd x(n, p);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < p; ++j) x(i, j) = normal(rng) + (j > 0 ? 0.6 * x(i, j - 1) : 0.0) + 3.0;
  }
  return x;
}

TEST(CausalPearsonCorrelationTest, MatchesATwoPassComputation) {
  const Eigen::MatrixXd x = RandomData(500, 4, kSeed);
  absl::StatusOr<Eigen::MatrixXd> r = PearsonCorrelation(x);
  ASSERT_TRUE(r.ok()) << r.status();
  for (int a = 0; a < 4; ++a) {
    for (int b = 0; b < 4; ++b) {
      double ma = 0, mb = 0;
      for (int i = 0; i < 500; ++i) {
        ma += x(i, a) / 500;
        mb += x(i, b) / 500;
      }
      double sab = 0, saa = 0, sbb = 0;
      for (int i = 0; i < 500; ++i) {
        sab += (x(i, a) - ma) * (x(i, b) - mb);
        saa += (x(i, a) - ma) * (x(i, a) - ma);
        sbb += (x(i, b) - mb) * (x(i, b) - mb);
      }
      EXPECT_NEAR((*r)(a, b), sab / std::sqrt(saa * sbb), 1e-14) << a << " " << b;
      EXPECT_LE(std::fabs((*r)(a, b)), 1.0);
    }
  }
  EXPECT_GT((*r)(0, 1), 0.3);  // the simulated dependence is there
}

TEST(CausalPearsonCorrelationTest, Errors) {
  Eigen::MatrixXd x = RandomData(10, 3, kSeed);
  x(4, 2) = std::nan("");
  absl::StatusOr<Eigen::MatrixXd> nan = PearsonCorrelation(x);
  ASSERT_FALSE(nan.ok());
  EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(nan.status().message().find("NaN in the data at sample row 5, column 3"),
            std::string::npos)
      << nan.status();
  Eigen::MatrixXd constant = RandomData(10, 3, kSeed);
  constant.col(1).setConstant(2.5);
  absl::StatusOr<Eigen::MatrixXd> c = PearsonCorrelation(constant);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("column 2 of the data is constant"), std::string::npos);
  EXPECT_EQ(PearsonCorrelation(Eigen::MatrixXd::Ones(1, 3)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(CausalAttentionCorrelationTest, UncentredSecondMoments) {
  // Rows are nodes. K = A A^T = [[0.5, 0.3], [0.3, 0.26]] for A = [[0.5, 0.5], [0.1, 0.5]].
  Eigen::MatrixXd a(2, 2);
  a << 0.5, 0.5, 0.1, 0.5;
  absl::StatusOr<Eigen::MatrixXd> r = AttentionCorrelation(a);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR((*r)(0, 1), 0.3 / std::sqrt(0.5 * 0.26), 1e-15);
  EXPECT_NEAR((*r)(1, 0), (*r)(0, 1), 1e-16);
  EXPECT_NEAR((*r)(0, 0), 1.0, 1e-15);
  // Centring would give a different number: the columns [0.5, 0.1] and [0.5, 0.5] have a
  // Pearson correlation undefined (constant second column); use three features instead.
  Eigen::MatrixXd b(3, 4);
  b << 0.7, 0.1, 0.1, 0.1,  //
      0.4, 0.3, 0.2, 0.1,   //
      0.25, 0.25, 0.25, 0.25 + 1e-3;
  absl::StatusOr<Eigen::MatrixXd> uncentred = AttentionCorrelation(b);
  absl::StatusOr<Eigen::MatrixXd> centred = PearsonCorrelation(b.transpose());
  ASSERT_TRUE(uncentred.ok() && centred.ok());
  EXPECT_GT((*uncentred)(0, 2), 0.5);  // every weight is positive, so uncentred rho is large
  EXPECT_LT((*centred)(0, 2), 0.0);
}

TEST(CausalAttentionCorrelationTest, RejectsAZeroRow) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Constant(3, 4, 0.25);
  a.row(1).setZero();
  absl::StatusOr<Eigen::MatrixXd> r = AttentionCorrelation(a);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("attention row 1"), std::string::npos);
}

TEST(CausalValidateCorrelationMatrixTest, AcceptsAndRejects) {
  Eigen::MatrixXd r(3, 3);
  r << 1, 0.5, 0.2, 0.5, 1, 0.3, 0.2, 0.3, 1;
  EXPECT_TRUE(ValidateCorrelationMatrix(r).ok());
  Eigen::MatrixXd rounding = r;
  rounding(0, 1) += 6e-17;  // printed with 17 digits, the two triangles can differ in the last bit
  rounding(2, 2) = 0.99999999999999989;
  EXPECT_TRUE(ValidateCorrelationMatrix(rounding).ok());

  const absl::Status not_square = ValidateCorrelationMatrix(Eigen::MatrixXd::Identity(2, 3));
  EXPECT_EQ(not_square.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(not_square.message().find("not square"), std::string::npos);
  Eigen::MatrixXd asymmetric = r;
  asymmetric(0, 1) = 0.6;
  const absl::Status s = ValidateCorrelationMatrix(asymmetric);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("not symmetric: entry (0, 1) = 0.6"), std::string::npos) << s;
  Eigen::MatrixXd nan = r;
  nan(1, 2) = std::nan("");
  EXPECT_NE(ValidateCorrelationMatrix(nan).message().find("not finite"), std::string::npos);
  Eigen::MatrixXd diagonal = r;
  diagonal(1, 1) = 2.0;
  EXPECT_NE(ValidateCorrelationMatrix(diagonal).message().find("expected 1"), std::string::npos);
  Eigen::MatrixXd big = r;
  big(0, 2) = big(2, 0) = 1.5;
  EXPECT_NE(ValidateCorrelationMatrix(big).message().find("outside [-1, 1]"), std::string::npos);
}

TEST(CausalUnrollTimeSeriesTest, PresentFirstLayout) {
  // Two variables over four steps: value = 10 * step + variable.
  Eigen::MatrixXd series(4, 2);
  for (int t = 0; t < 4; ++t) {
    series(t, 0) = 10 * t;
    series(t, 1) = 10 * t + 1;
  }
  absl::StatusOr<Eigen::MatrixXd> u = UnrollTimeSeries(series, 3);
  ASSERT_TRUE(u.ok());
  ASSERT_EQ(u->rows(), 2);
  ASSERT_EQ(u->cols(), 6);
  // Sample 0 covers steps 0..2: time t is step 2, t-1 step 1, t-2 step 0.
  Eigen::RowVectorXd expected(6);
  expected << 20, 21, 10, 11, 0, 1;
  EXPECT_EQ(u->row(0), expected);
  expected << 30, 31, 20, 21, 10, 11;
  EXPECT_EQ(u->row(1), expected);
  EXPECT_EQ(UnrollTimeSeries(series, 1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(UnrollTimeSeries(series, 5).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace avdrl::causal
