// RolloutBatch: T policy steps x E environment copies of experience, the unit that the PPO and
// imitation updates train on. avdrl-train's collector fills one; the distributed learner assembles
// one from actor chunks (by actor id, then chunk sequence) and calls the same updates.
#ifndef AVDRL_COMMON_RL_ROLLOUT_H_
#define AVDRL_COMMON_RL_ROLLOUT_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "common/sim/shapes.h"

namespace avdrl::rl {

inline constexpr int kObsSize = sim::kObsSize;      // 7 x 5 floats, row-major (common/sim/shapes.h)
inline constexpr int kActionDim = sim::kActionDim;  // (throttle, steering)

// Step t of env copy e is at index t * num_envs + e (per-step arrays are step-major).
struct RolloutBatch {
  int num_steps = 0;  // T
  int num_envs = 0;   // E

  std::vector<float> observations;   // (T E) x 35: the observation the action was chosen on
  std::vector<float> actions;        // (T E) x 2: the sampled action, unclipped
  std::vector<float> log_probs;      // (T E): the behaviour policy's log-prob of `actions`
  std::vector<float> values;         // (T E): the behaviour policy's V(observation)
  std::vector<float> rewards;        // (T E): reward of the step
  std::vector<uint8_t> terminated;   // (T E): the episode ended in a terminal state (crash, off road)
  std::vector<uint8_t> truncated;    // (T E): the episode hit the time limit
  // (T E): V(final observation of the ended episode) where truncated and not terminated, which
  // GAE bootstraps from; ignored elsewhere (0).
  std::vector<float> final_values;
  std::vector<float> last_values;    // (E): V(observation after the last step), the bootstrap

  // Imitation labels, empty outside the imitation phase: the expert's action mean and value on
  // each observation.
  std::vector<float> expert_means;   // (T E) x 2
  std::vector<float> expert_values;  // (T E)

  int64_t size() const { return int64_t{num_steps} * num_envs; }
  // Sizes every array for T x E (contents unspecified); the expert arrays only if asked.
  void Resize(int steps, int envs, bool with_expert_labels);
};

// Copies every array of `part` (T x n copies) into copies [begin, begin + n) of `whole` (T x E,
// already sized with expert labels iff part has them): the inverse of splitting a batch by env
// copies, as ParallelCollector merges its groups. REQUIRES: same T, begin + n <= E.
void PlaceEnvColumns(const RolloutBatch& part, int begin, RolloutBatch* whole);

// OK when every array has the size T x E asks for and every number is finite (expert arrays
// only when `need_expert_labels`). InvalidArgument naming the first bad array otherwise.
absl::Status ValidateRolloutBatch(const RolloutBatch& batch, bool need_expert_labels);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_ROLLOUT_H_
