#include "evaluator/lane_change.h"

#include <cassert>
#include <cstdlib>

namespace avdrl::evaluator {

const char* LaneChangeTypeName(LaneChangeType type) {
  switch (type) {
    case LaneChangeType::kLeftFromRight: return "left_right_to_middle";
    case LaneChangeType::kLeftFromMiddle: return "left_middle_to_left";
    case LaneChangeType::kRightFromLeft: return "right_left_to_middle";
    case LaneChangeType::kRightFromMiddle: return "right_middle_to_right";
  }
  return "unknown";
}

const char* LaneChangeTypeTitle(LaneChangeType type) {
  switch (type) {
    case LaneChangeType::kLeftFromRight: return "left change, right -> middle lane";
    case LaneChangeType::kLeftFromMiddle: return "left change, middle -> left lane";
    case LaneChangeType::kRightFromLeft: return "right change, left -> middle lane";
    case LaneChangeType::kRightFromMiddle: return "right change, middle -> right lane";
  }
  return "unknown";
}

LaneChangeType ClassifyLaneChange(int from_lane, int to_lane, int lanes_count) {
  assert(std::abs(from_lane - to_lane) == 1);
  assert(from_lane >= 0 && from_lane < lanes_count && to_lane >= 0 && to_lane < lanes_count);
  (void)lanes_count;
  if (to_lane < from_lane) {
    return from_lane == lanes_count - 1 ? LaneChangeType::kLeftFromRight
                                        : LaneChangeType::kLeftFromMiddle;
  }
  return from_lane == 0 ? LaneChangeType::kRightFromLeft : LaneChangeType::kRightFromMiddle;
}

std::vector<LaneChange> DetectLaneChanges(absl::Span<const int> lanes, int lanes_count,
                                          int reversal_window_steps) {
  assert(lanes_count >= 1 && reversal_window_steps >= 0);
  std::vector<LaneChange> kept;  // used as the stack of the reversal rule
  for (size_t t = 1; t < lanes.size(); ++t) {
    const int prev = lanes[t - 1], cur = lanes[t];
    assert(prev >= 0 && prev < lanes_count && cur >= 0 && cur < lanes_count);
    const int dir = cur < prev ? -1 : 1;
    for (int from = prev; from != cur; from += dir) {
      const int to = from + dir;
      const int step = static_cast<int>(t);
      if (!kept.empty() && kept.back().from_lane == to && kept.back().to_lane == from &&
          step - kept.back().step <= reversal_window_steps) {
        kept.pop_back();  // reversed within the window: neither counts
        continue;
      }
      kept.push_back(LaneChange{step, from, to, ClassifyLaneChange(from, to, lanes_count), false});
    }
  }
  const int last = static_cast<int>(lanes.size()) - 1;
  for (LaneChange& c : kept) c.censored = last - c.step < reversal_window_steps;
  return kept;
}

}  // namespace avdrl::evaluator
