#include "common/nn/adam.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace avdrl::nn {
namespace {

// Two steps of PyTorch's Adam written out in double for one parameter.
TEST(AdamTest, MatchesTorchFormula) {
  const AdamOptions opt{0.9, 0.999, 1e-5};
  Adam adam(2, opt);
  std::vector<float> p = {1.0f, -2.0f};
  const float g1[2] = {0.5f, -0.1f}, g2[2] = {0.25f, 0.3f};
  const double lr = 0.01;
  adam.Step(g1, lr, p.data());
  adam.Step(g2, lr, p.data());
  for (int k = 0; k < 2; ++k) {
    double x = k == 0 ? 1.0 : -2.0, m = 0, v = 0;
    const double gs[2] = {g1[k], g2[k]};
    for (int t = 1; t <= 2; ++t) {
      m = 0.9 * m + 0.1 * gs[t - 1];
      v = 0.999 * v + 0.001 * gs[t - 1] * gs[t - 1];
      x -= lr / (1 - std::pow(0.9, t)) * m / (std::sqrt(v) / std::sqrt(1 - std::pow(0.999, t)) + 1e-5);
    }
    EXPECT_NEAR(p[k], x, 1e-6) << k;
  }
  EXPECT_EQ(adam.step(), 2);
}

TEST(AdamTest, RestoreAndReset) {
  Adam adam(3, AdamOptions{});
  EXPECT_EQ(adam.Restore({1, 2}, {1, 2, 3}, 4).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(adam.Restore({1, 2, 3}, {1, 2, 3}, -1).code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(adam.Restore({1, 2, 3}, {4, 5, 6}, 7).ok());
  EXPECT_EQ(adam.m()[2], 3.0f);
  EXPECT_EQ(adam.step(), 7);
  adam.Reset();
  EXPECT_EQ(adam.m()[2], 0.0f);
  EXPECT_EQ(adam.v()[0], 0.0f);
  EXPECT_EQ(adam.step(), 0);
}

}  // namespace
}  // namespace avdrl::nn
