// Hand-built episodes with known lane changes and attention, shared by the explainability and
// figure tests.
#ifndef AVDRL_TESTS_EVALUATOR_SYNTHETIC_TRACE_H_
#define AVDRL_TESTS_EVALUATOR_SYNTHETIC_TRACE_H_

#include <vector>

#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator::test {

inline constexpr int kHeads = 2;
inline constexpr double kDt = 0.2;

// Weight of the left leader in ep0: falls linearly with distance, so r(weight, distance) = -1.
inline double LeftLeaderDistance(int t) { return 100.0 - 3.0 * t; }
inline float LeftLeaderWeight(int t, int head) {
  return static_cast<float>((0.9 - LeftLeaderDistance(t) / 200.0) * (head == 0 ? 1.0 : 0.5));
}

inline void SetWeight(proto::TraceStep* s, int slot, int head, float w) {
  float* a = s->mutable_attention()->mutable_data() + head * sim::kObsRows;
  a[0] -= w;
  a[slot] = w;
}

inline proto::EpisodeTrace Episode(int k, const std::vector<int>& lanes) {
  proto::EpisodeTrace ep;
  ep.set_episode(k);
  ep.set_seed(50 + k);
  const int T = static_cast<int>(lanes.size()) - 1;
  for (int t = 0; t < T; ++t) *ep.add_steps() = MakeStep(t, kDt, 6.0 * t, 30, lanes[t], 9.0, kHeads);
  ep.mutable_final_ego()->set_lane(lanes.back());
  ep.mutable_final_ego()->set_x_m(6.0 * T);
  return ep;
}

// ep0: right (2) -> middle (1) at step 30 with the left leader closing in before it.
// ep1: middle -> right at 10 (right leader seen at steps 4..9), right -> middle at 25.
// ep2: flicker 1 -> 0 -> 1 within the reversal window: no lane change.
inline std::vector<proto::EpisodeTrace> SyntheticEpisodes() {
  std::vector<int> l0(61, 1);
  for (int t = 0; t < 30; ++t) l0[t] = 2;
  proto::EpisodeTrace ep0 = Episode(0, l0);
  for (int t = 0; t < 30; ++t) {
    proto::TraceStep* s = ep0.mutable_steps(t);
    proto::SlotState* o = s->mutable_slots(sim::kSlotLeftLeader);
    o->set_present(true);
    o->set_distance_m(LeftLeaderDistance(t));
    for (int h = 0; h < kHeads; ++h) SetWeight(s, sim::kSlotLeftLeader, h, LeftLeaderWeight(t, h));
  }
  for (int t = 30; t < 60; ++t) {
    proto::TraceStep* s = ep0.mutable_steps(t);
    s->mutable_slots(sim::kSlotLeader)->set_present(true);
    s->mutable_slots(sim::kSlotLeader)->set_distance_m(20);
    for (int h = 0; h < kHeads; ++h) SetWeight(s, sim::kSlotLeader, h, 0.6f);
  }
  std::vector<int> l1(41, 1);
  for (int t = 10; t < 25; ++t) l1[t] = 2;
  proto::EpisodeTrace ep1 = Episode(1, l1);
  for (int t = 4; t < 10; ++t) SetSlot(ep1.mutable_steps(t), sim::kSlotRightLeader, 50.0 + t, 0.3f, kHeads);
  std::vector<int> l2(21, 1);
  l2[5] = 0;
  l2[6] = 0;
  return {ep0, ep1, Episode(2, l2)};
}

}  // namespace avdrl::evaluator::test

#endif  // AVDRL_TESTS_EVALUATOR_SYNTHETIC_TRACE_H_
