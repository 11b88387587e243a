#include "learner/chunk_placement.h"

#include <algorithm>
#include <cstdint>

namespace avdrl::learner {

void PlaceChunk(const proto::TrajectoryChunk& c, int t0, int col, bool imitation, rl::RolloutBatch* b) {
  const int e_n = c.num_envs(), n = b->num_envs;
  for (int t = 0; t < c.num_steps(); ++t) {
    for (int e = 0; e < e_n; ++e) {
      const int64_t src = static_cast<int64_t>(t) * e_n + e;
      const int64_t dst = static_cast<int64_t>(t0 + t) * n + col + e;
      std::copy_n(c.observations().data() + src * rl::kObsSize, rl::kObsSize,
                  &b->observations[dst * rl::kObsSize]);
      std::copy_n(c.actions().data() + src * rl::kActionDim, rl::kActionDim,
                  &b->actions[dst * rl::kActionDim]);
      b->log_probs[dst] = c.log_probs(static_cast<int>(src));
      b->values[dst] = c.values(static_cast<int>(src));
      b->rewards[dst] = c.rewards(static_cast<int>(src));
      b->terminated[dst] = static_cast<uint8_t>(c.terminated()[src]);
      b->truncated[dst] = static_cast<uint8_t>(c.truncated()[src]);
      b->final_values[dst] = c.truncation_values(static_cast<int>(src));
      if (imitation) {
        b->expert_means[dst * 2] = c.expert_means(static_cast<int>(src * 2));
        b->expert_means[dst * 2 + 1] = c.expert_means(static_cast<int>(src * 2 + 1));
        b->expert_values[dst] = c.expert_values(static_cast<int>(src));
      }
    }
  }
}

}  // namespace avdrl::learner
