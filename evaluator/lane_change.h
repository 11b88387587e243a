// Lane changes of the ego, detected from its lane index over an episode and classified into the
// paper's four subtypes (section IV-B): left from the right to the middle lane, left from the
// middle to the left lane, right from the left to the middle lane, right from the middle to the
// right lane. Lane 0 is the leftmost; "left" means the lane index decreases (highway-env's
// LANE_LEFT, common/sim/observation.h).
//
// The rule (docs/evaluator.md, "Lane changes"):
//  * The input is the lane index at each sample 0..T of an episode: the state before each of the
//    T policy steps, then the state after the last one. A change is a sample t >= 1 whose lane
//    differs from sample t - 1; its lane-change point is t (the first sample in the new lane),
//    at time t * policy period. Sample 0 can never be a change (the reset lane is not a change).
//  * A jump of k > 1 lanes between two samples is k one-lane changes at the same point.
//  * Reversals: changes are taken in order onto a stack; a change that goes back to the source
//    lane of the change on top of the stack within `reversal_window_steps` samples removes that
//    change and is itself dropped (counts as none). Nested flicker (a->b->c->b->a within the
//    window) therefore cancels completely.
//  * Episode edges: a kept change less than `reversal_window_steps` samples before the last
//    sample could still have been reversed after the episode ended; it is kept (the ego finished
//    in the new lane) and marked `censored`. A change near the start is kept like any other; the
//    analyses that look back from it use the samples that exist.
//  * Subtypes by the source lane: the rightmost lane (lanes_count - 1) for a left change, the
//    leftmost (0) for a right change, any other lane is "middle". With three lanes these are
//    exactly the paper's four; with two lanes only the two edge subtypes occur.
#ifndef AVDRL_EVALUATOR_LANE_CHANGE_H_
#define AVDRL_EVALUATOR_LANE_CHANGE_H_

#include <array>
#include <vector>

#include "absl/types/span.h"

namespace avdrl::evaluator {

enum class LaneChangeType : int {
  kLeftFromRight = 0,   // left change, right lane -> middle lane
  kLeftFromMiddle = 1,  // left change, middle lane -> left lane
  kRightFromLeft = 2,   // right change, left lane -> middle lane
  kRightFromMiddle = 3, // right change, middle lane -> right lane
};
inline constexpr int kNumLaneChangeTypes = 4;

// File-name-safe identifiers ("left_right_to_middle", ...) and readable titles.
const char* LaneChangeTypeName(LaneChangeType type);
const char* LaneChangeTypeTitle(LaneChangeType type);
inline constexpr std::array<LaneChangeType, kNumLaneChangeTypes> kAllLaneChangeTypes = {
    LaneChangeType::kLeftFromRight, LaneChangeType::kLeftFromMiddle,
    LaneChangeType::kRightFromLeft, LaneChangeType::kRightFromMiddle};

inline bool IsLeft(LaneChangeType type) {
  return type == LaneChangeType::kLeftFromRight || type == LaneChangeType::kLeftFromMiddle;
}

struct LaneChange {
  int step = 0;       // the lane-change point: the first sample in the new lane (>= 1)
  int from_lane = 0;
  int to_lane = 0;    // from_lane - 1 (left) or from_lane + 1 (right)
  LaneChangeType type = LaneChangeType::kLeftFromRight;
  bool censored = false;  // fewer than the reversal window's samples followed it

  bool left() const { return to_lane < from_lane; }
  bool operator==(const LaneChange&) const = default;
};

// The kept lane changes of one episode, in order. `lanes`: the lane index at samples 0..T.
// REQUIRES: lanes_count >= 1, reversal_window_steps >= 0, every lane in [0, lanes_count).
std::vector<LaneChange> DetectLaneChanges(absl::Span<const int> lanes, int lanes_count,
                                          int reversal_window_steps);

// The subtype of a one-lane change. REQUIRES: |from - to| == 1, both in [0, lanes_count).
LaneChangeType ClassifyLaneChange(int from_lane, int to_lane, int lanes_count);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_LANE_CHANGE_H_
