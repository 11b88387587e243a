#include "common/rl/gae.h"

#include <cmath>
#include <vector>

#include "common/util/rng.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

RolloutBatch RandomBatch(int steps, int envs, uint64_t seed) {
  Rng rng(seed);
  RolloutBatch b;
  b.Resize(steps, envs, false);
  for (int64_t k = 0; k < b.size(); ++k) {
    b.rewards[k] = static_cast<float>(rng.Uniform(-1, 2));
    b.values[k] = static_cast<float>(rng.Uniform(-3, 3));
    const double u = rng.Uniform01();
    b.terminated[k] = u < 0.08;
    b.truncated[k] = u > 0.9 || (u > 0.05 && u < 0.08);  // some steps are both
    b.final_values[k] = b.truncated[k] ? static_cast<float>(rng.Uniform(-3, 3)) : 0.0f;
  }
  for (int e = 0; e < envs; ++e) b.last_values[e] = static_cast<float>(rng.Uniform(-3, 3));
  return b;
}

// The definition, written as a double loop: A_t = sum_{l >= 0} (gamma lambda)^l delta_{t+l} over
// the steps up to the end of t's episode (or of the batch), with delta bootstrapped from V(s_{l+1})
// inside the episode, from V(final obs) at a truncation, from nothing at a termination, and from
// last_values after the last step.
double NaiveAdvantage(const RolloutBatch& b, double gamma, double lambda, int t0, int e) {
  double sum = 0, weight = 1;
  for (int t = t0; t < b.num_steps; ++t) {
    const int64_t k = int64_t{t} * b.num_envs + e;
    double next;
    bool stop = false;
    if (b.terminated[k]) {
      next = 0;
      stop = true;
    } else if (b.truncated[k]) {
      next = b.final_values[k];
      stop = true;
    } else if (t + 1 < b.num_steps) {
      next = b.values[k + b.num_envs];
    } else {
      next = b.last_values[e];
    }
    const double delta = b.rewards[k] + gamma * next - b.values[k];
    sum += weight * delta;
    weight *= gamma * lambda;
    if (stop) break;
  }
  return sum;
}

TEST(GaeTest, EqualsNaiveDoubleLoopWithTerminationsAndTruncations) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    const RolloutBatch b = RandomBatch(50, 4, seed);
    int terminated = 0, truncated = 0, both = 0;
    for (int64_t k = 0; k < b.size(); ++k) {
      terminated += b.terminated[k] && !b.truncated[k];
      truncated += b.truncated[k] && !b.terminated[k];
      both += b.terminated[k] && b.truncated[k];
    }
    ASSERT_GT(terminated, 3);
    ASSERT_GT(truncated, 3);
    ASSERT_GT(both, 1);
    for (double lambda : {0.0, 0.95, 1.0}) {
      std::vector<float> adv, ret;
      ComputeGae(b, 0.99, lambda, &adv, &ret);
      for (int t = 0; t < b.num_steps; ++t) {
        for (int e = 0; e < b.num_envs; ++e) {
          const int64_t k = int64_t{t} * b.num_envs + e;
          const double expected = NaiveAdvantage(b, 0.99, lambda, t, e);
          EXPECT_NEAR(adv[k], expected, 1e-5 * (1 + std::abs(expected))) << t << " " << e;
          EXPECT_NEAR(ret[k], expected + b.values[k], 1e-5 * (1 + std::abs(expected)));
        }
      }
    }
  }
}

// A hand-worked case: one env, 3 steps, truncated at step 1 (bootstrapped from V(final) = 10),
// the last step bootstrapped from last_values.
TEST(GaeTest, HandWorkedTruncation) {
  RolloutBatch b;
  b.Resize(3, 1, false);
  b.rewards = {1, 2, 3};
  b.values = {0.5, 1, 1.5};
  b.terminated = {0, 0, 0};
  b.truncated = {0, 1, 0};
  b.final_values = {0, 10, 0};
  b.last_values = {4};
  std::vector<float> adv, ret;
  const double g = 0.9, l = 0.5;
  ComputeGae(b, g, l, &adv, &ret);
  const double a2 = 3 + g * 4 - 1.5;
  const double a1 = 2 + g * 10 - 1;
  const double a0 = (1 + g * 1 - 0.5) + g * l * a1;
  EXPECT_NEAR(adv[2], a2, 1e-6);
  EXPECT_NEAR(adv[1], a1, 1e-6);
  EXPECT_NEAR(adv[0], a0, 1e-6);
  EXPECT_NEAR(ret[0], a0 + 0.5, 1e-6);
  // Terminated instead: no bootstrap at all (and terminated wins over truncated).
  b.terminated = {0, 1, 0};
  ComputeGae(b, g, l, &adv, &ret);
  EXPECT_NEAR(adv[1], 2 - 1, 1e-6);
}

}  // namespace
}  // namespace avdrl::rl
