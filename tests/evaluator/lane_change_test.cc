#include "evaluator/lane_change.h"

#include <vector>

#include "gtest/gtest.h"

namespace avdrl::evaluator {
namespace {

using T = LaneChangeType;

std::vector<LaneChange> Detect(const std::vector<int>& lanes, int window = 3, int count = 3) {
  return DetectLaneChanges(lanes, count, window);
}

TEST(LaneChange, ClassifiesThePapersFourSubtypes) {
  EXPECT_EQ(ClassifyLaneChange(2, 1, 3), T::kLeftFromRight);
  EXPECT_EQ(ClassifyLaneChange(1, 0, 3), T::kLeftFromMiddle);
  EXPECT_EQ(ClassifyLaneChange(0, 1, 3), T::kRightFromLeft);
  EXPECT_EQ(ClassifyLaneChange(1, 2, 3), T::kRightFromMiddle);
  // Two lanes: only the edge subtypes; four lanes: inner lanes are "middle".
  EXPECT_EQ(ClassifyLaneChange(1, 0, 2), T::kLeftFromRight);
  EXPECT_EQ(ClassifyLaneChange(0, 1, 2), T::kRightFromLeft);
  EXPECT_EQ(ClassifyLaneChange(2, 1, 4), T::kLeftFromMiddle);
  EXPECT_EQ(ClassifyLaneChange(3, 2, 4), T::kLeftFromRight);
}

TEST(LaneChange, NoChange) {
  EXPECT_TRUE(Detect({}).empty());
  EXPECT_TRUE(Detect({1}).empty());
  EXPECT_TRUE(Detect({1, 1, 1, 1}).empty());
}

TEST(LaneChange, SingleChangesWithTheirPoint) {
  // right lane (2) -> middle (1) at sample 4, then middle -> left (0) at sample 12.
  const std::vector<int> lanes = {2, 2, 2, 2, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0};
  const std::vector<LaneChange> c = Detect(lanes);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0], (LaneChange{4, 2, 1, T::kLeftFromRight, false}));
  EXPECT_EQ(c[1], (LaneChange{12, 1, 0, T::kLeftFromMiddle, false}));
  EXPECT_TRUE(c[0].left());
  const std::vector<LaneChange> r = Detect({0, 0, 1, 1, 1, 1, 2, 2, 2, 2});
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].type, T::kRightFromLeft);
  EXPECT_EQ(r[1].type, T::kRightFromMiddle);
  EXPECT_FALSE(r[1].left());
}

TEST(LaneChange, ReversalWithinTheWindowCountsAsNone) {
  // 1 -> 0 at 3, back 0 -> 1 at 5: 2 samples apart, window 3: neither counts.
  EXPECT_TRUE(Detect({1, 1, 1, 0, 0, 1, 1, 1, 1, 1}).empty());
  // Exactly at the window (3 samples) still counts as a reversal ...
  EXPECT_TRUE(Detect({1, 1, 1, 0, 0, 0, 1, 1, 1, 1}).empty());
  // ... one sample later it is two real changes.
  const std::vector<LaneChange> c = Detect({1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1});
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].type, T::kLeftFromMiddle);
  EXPECT_EQ(c[1].type, T::kRightFromLeft);
  // Window 0 disables the rule.
  EXPECT_EQ(Detect({1, 0, 1, 1}, 0).size(), 2u);
}

TEST(LaneChange, FlickerAndNestedReversalsCancel) {
  // Flicker on a lane boundary, then the ego really settles in lane 0.
  const std::vector<LaneChange> c = Detect({1, 1, 0, 1, 0, 0, 0, 0, 0, 0});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0], (LaneChange{4, 1, 0, T::kLeftFromMiddle, false}));
  // a -> b -> c -> b -> a within the window: nothing.
  EXPECT_TRUE(Detect({2, 2, 1, 0, 1, 2, 2, 2, 2, 2}, 4).empty());
  // A change that is not reversed by its successor stays; a later reversal of it (out of the
  // window) is a change of its own.
  EXPECT_EQ(Detect({2, 1, 1, 1, 1, 1, 2, 2, 2, 2}, 3).size(), 2u);
}

TEST(LaneChange, JumpOfTwoLanesIsTwoChangesAtOnePoint) {
  const std::vector<LaneChange> c = Detect({2, 2, 0, 0, 0, 0, 0});
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0], (LaneChange{2, 2, 1, T::kLeftFromRight, false}));
  EXPECT_EQ(c[1], (LaneChange{2, 1, 0, T::kLeftFromMiddle, false}));
}

TEST(LaneChange, EpisodeEdges) {
  // A change at the first possible point (sample 1) is a change like any other.
  const std::vector<LaneChange> first = Detect({1, 0, 0, 0, 0, 0});
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(first[0].step, 1);
  EXPECT_FALSE(first[0].censored);
  // A change on the last sample (after the last step) is kept but censored: nothing after it
  // could show a reversal.
  const std::vector<LaneChange> last = Detect({1, 1, 1, 1, 2});
  ASSERT_EQ(last.size(), 1u);
  EXPECT_EQ(last[0].step, 4);
  EXPECT_TRUE(last[0].censored);
  // Censored while fewer than `window` samples follow it: 2 samples follow, window 3.
  EXPECT_TRUE(Detect({1, 1, 2, 2, 2})[0].censored);
  EXPECT_FALSE(Detect({1, 1, 2, 2, 2, 2})[0].censored);
  // A reversal right at the end still cancels.
  EXPECT_TRUE(Detect({1, 1, 1, 1, 2, 1}).empty());
}

}  // namespace
}  // namespace avdrl::evaluator
