// Synthetic attention traces with a known causal structure, for the causality tests: episodes with
// lane changes at chosen steps and attention weights drawn from linear-Gaussian models.
#ifndef AVDRL_TESTS_EVALUATOR_CAUSAL_SYNTHETIC_H_
#define AVDRL_TESTS_EVALUATOR_CAUSAL_SYNTHETIC_H_

#include <array>
#include <random>
#include <vector>

#include "common/sim/observation.h"
#include "proto/eval.pb.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator::test {

using SlotWeights = std::array<double, sim::kObsRows>;

// An episode whose ego is in lanes[t] before step t (lanes has T + 1 entries, the last one is the
// lane after the final step), `heads` heads of attention all on the ego.
inline proto::EpisodeTrace LaneEpisode(int k, const std::vector<int>& lanes, int heads, double dt_s) {
  proto::EpisodeTrace ep;
  ep.set_episode(k);
  ep.set_seed(100 + k);
  const int T = static_cast<int>(lanes.size()) - 1;
  for (int t = 0; t < T; ++t) *ep.add_steps() = MakeStep(t, dt_s, 6.0 * t, 30, lanes[t], 9.0, heads);
  ep.mutable_final_ego()->set_lane(lanes.back());
  ep.mutable_final_ego()->set_x_m(6.0 * T);
  return ep;
}

// Sets the weights of head `head` (0-based) at step t.
inline void SetAttention(proto::EpisodeTrace* ep, int t, int head, const SlotWeights& w) {
  float* a = ep->mutable_steps(t)->mutable_attention()->mutable_data() + head * sim::kObsRows;
  for (int j = 0; j < sim::kObsRows; ++j) a[j] = static_cast<float>(w[j]);
}

inline SlotWeights AttentionAt(const proto::EpisodeTrace& ep, int t, int head) {
  SlotWeights w{};
  for (int j = 0; j < sim::kObsRows; ++j) w[j] = ep.steps(t).attention(head * sim::kObsRows + j);
  return w;
}

// Independent standard normal weights for every slot.
inline SlotWeights Noise(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  SlotWeights w{};
  for (double& x : w) x = normal(*rng);
  return w;
}

}  // namespace avdrl::evaluator::test

#endif  // AVDRL_TESTS_EVALUATOR_CAUSAL_SYNTHETIC_H_
