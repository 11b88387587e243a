#include "common/rl/parallel.h"

#include <atomic>
#include <vector>

#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

TEST(PartRunnerTest, EveryPartRunsOncePerRun) {
  for (int parts : {1, 2, 3}) {
    PartRunner runner(parts);
    EXPECT_EQ(runner.num_parts(), parts);
    std::vector<std::atomic<int>> counts(parts);
    for (int r = 0; r < 500; ++r) {
      std::vector<int> seen(parts, 0);
      runner.Run([&](int part) {
        ++seen[part];
        ++counts[part];
      });
      for (int p = 0; p < parts; ++p) ASSERT_EQ(seen[p], 1) << parts << " " << r;
    }
    for (int p = 0; p < parts; ++p) EXPECT_EQ(counts[p].load(), 500);
  }
}

}  // namespace
}  // namespace avdrl::rl
