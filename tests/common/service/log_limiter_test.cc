#include "common/service/log_limiter.h"

#include "gtest/gtest.h"

namespace avdrl::service {
namespace {

using namespace std::chrono_literals;

TEST(LogLimiterTest, KeepsABurstPerKindPerWindowAndCountsTheRest) {
  LogLimiter limiter(2, 10s);
  const auto t0 = LogLimiter::Clock::time_point() + 1000s;
  int64_t suppressed = -1;
  EXPECT_TRUE(limiter.Allow("a", t0, &suppressed));
  EXPECT_EQ(suppressed, 0);
  EXPECT_TRUE(limiter.Allow("a", t0 + 1s));
  for (int i = 0; i < 7; ++i) EXPECT_FALSE(limiter.Allow("a", t0 + 2s));
  EXPECT_TRUE(limiter.Allow("b", t0 + 2s, &suppressed));  // another kind has its own burst
  EXPECT_EQ(suppressed, 0);
  EXPECT_FALSE(limiter.Allow("a", t0 + 9999ms));
  // A new window: the first line says how many were left out (8), then the count starts again.
  EXPECT_TRUE(limiter.Allow("a", t0 + 10s, &suppressed));
  EXPECT_EQ(suppressed, 8);
  EXPECT_TRUE(limiter.Allow("a", t0 + 11s, &suppressed));
  EXPECT_EQ(suppressed, 0);
  EXPECT_FALSE(limiter.Allow("a", t0 + 12s));
}

TEST(LogLimiterTest, KeepsABoundedNumberOfKinds) {
  LogLimiter limiter(1, 10s);
  const auto t = LogLimiter::Clock::time_point() + 1000s;
  for (int i = 0; i < 10000; ++i) EXPECT_TRUE(limiter.Allow("kind" + std::to_string(i), t));
}

}  // namespace
}  // namespace avdrl::service
