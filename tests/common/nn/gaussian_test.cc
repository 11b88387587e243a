#include "common/nn/gaussian.h"

#include <cmath>
#include <numbers>
#include <vector>

#include "common/nn/random.h"
#include "common/util/rng.h"
#include "gtest/gtest.h"
#include "tests/common/nn/grad_check.h"
#include "tests/common/nn/test_util.h"

namespace avdrl::nn {
namespace {

using testing::AllIndices;
using testing::CheckGradient;

// x = [mean (2), log_std (2), action (2)].
TEST(GaussianTest, LogProbGradient) {
  Rng rng(1);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<double> x = testing::RandomVector<double>(6, &rng, 1.5);
    auto f = [](const std::vector<double>& v) { return GaussianLogProb(v.data(), v.data() + 2, v.data() + 4, 2); };
    std::vector<double> analytic(6, 0.0);
    GaussianLogProbGrad(x.data(), x.data() + 2, x.data() + 4, 2, analytic.data(), analytic.data() + 2);
    analytic[4] = -analytic[0];  // d/da = -d/dmu
    analytic[5] = -analytic[1];
    CheckGradient("gaussian log-prob", f, x, analytic, AllIndices(6));
  }
}

TEST(GaussianTest, EntropyGradient) {
  std::vector<double> log_std = {0.3, -1.2};
  auto f = [](const std::vector<double>& v) { return GaussianEntropy(v.data(), 2); };
  // d entropy / d log_std_d = 1: analytic ones, numeric (h + h)/2h rounded.
  std::vector<double> analytic = {1.0, 1.0};
  testing::GradCheckOptions opt;
  opt.step = 1e-5;
  CheckGradient("gaussian entropy", f, log_std, analytic, AllIndices(2), opt);
}

TEST(GaussianTest, LogProbAndEntropyValues) {
  const double mean[2] = {0.5, -0.25}, log_std[2] = {std::log(0.5), 0.0}, a[2] = {1.0, 0.75};
  const double expected = -0.5 * std::pow((1.0 - 0.5) / 0.5, 2) - std::log(0.5) -
                          0.5 * std::pow(1.0, 2) - 0.0 - std::log(2 * std::numbers::pi);
  EXPECT_NEAR(GaussianLogProb(mean, log_std, a, 2), expected, 1e-14);
  EXPECT_NEAR(GaussianEntropy(log_std, 2), 1.0 + std::log(2 * std::numbers::pi) + std::log(0.5), 1e-14);
  const float meanf[2] = {0.5f, -0.25f}, lsf[2] = {std::log(0.5f), 0.0f}, af[2] = {1.0f, 0.75f};
  EXPECT_NEAR(GaussianLogProb(meanf, lsf, af, 2), expected, 1e-5);
}

TEST(GaussianTest, StandardNormalIsBoxMullerAndStandard) {
  Rng a(5), b(5);
  const double u1 = b.Uniform01(), u2 = b.Uniform01();
  EXPECT_EQ(StandardNormal(&a), std::sqrt(-2 * std::log(1 - u1)) * std::cos(2 * std::numbers::pi * u2));
  Rng rng(9);
  const int n = 200000;
  double sum = 0, sum2 = 0;
  for (int k = 0; k < n; ++k) {
    const double z = StandardNormal(&rng);
    sum += z;
    sum2 += z * z;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum2 / n, 1.0, 0.01);
}

TEST(GaussianTest, SampleActionsUsesOneStreamPerSample) {
  PolicyOutputs<float> out;
  out.mean.resize(2, 3);
  out.mean << 0.1f, 0.2f, 0.3f, -0.1f, -0.2f, -0.3f;
  out.log_std.resize(2);
  out.log_std << -0.5f, 0.25f;
  std::vector<Rng> rngs = {Rng(1), Rng(2), Rng(3)};
  std::vector<float> actions(6), logp(3);
  SampleActions(out, false, rngs.data(), actions.data(), logp.data());
  for (int b = 0; b < 3; ++b) {
    Rng r(b + 1);
    float expected[2];
    SampleGaussian(out.mean.col(b).data(), out.log_std.data(), 2, &r, expected);
    EXPECT_EQ(actions[2 * b], expected[0]);
    EXPECT_EQ(actions[2 * b + 1], expected[1]);
    EXPECT_EQ(logp[b], GaussianLogProb(out.mean.col(b).data(), out.log_std.data(), expected, 2));
    EXPECT_TRUE(r == rngs[b]);  // each stream advanced by exactly its own draws
  }
  SampleActions(out, true, nullptr, actions.data(), logp.data());
  EXPECT_EQ(actions[0], 0.1f);
  EXPECT_EQ(actions[5], -0.3f);
  EXPECT_EQ(ClipAction(1.5f), 1.0f);
  EXPECT_EQ(ClipAction(-3.0f), -1.0f);
  EXPECT_EQ(ClipAction(0.25f), 0.25f);
}

TEST(RandomTest, DeriveSeedSeparatesStreams) {
  EXPECT_EQ(DeriveSeed(1, 2, 3), DeriveSeed(1, 2, 3));
  EXPECT_NE(DeriveSeed(1, 2, 3), DeriveSeed(1, 2, 4));
  EXPECT_NE(DeriveSeed(1, 2, 3), DeriveSeed(1, 3, 3));
  EXPECT_NE(DeriveSeed(1, 2, 3), DeriveSeed(2, 2, 3));
}

}  // namespace
}  // namespace avdrl::nn
