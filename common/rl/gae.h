// Generalised advantage estimation (Schulman et al. 2016) as Stable-Baselines3 computes it, with
// truncation bootstrapped and termination not (docs/training.md sections 3 and 12.1):
//   next value of step t:  V(s_{t+1}) when the episode goes on (last_values[e] after the last step),
//                          final_values[t] when truncated and not terminated, 0 when terminated
//   delta_t = r_t + gamma * next value - V(s_t)
//   A_t = delta_t + gamma * lambda * A_{t+1}   (A_{t+1} = 0 when step t ended its episode)
//   returns_t = A_t + V(s_t)
#ifndef AVDRL_COMMON_RL_GAE_H_
#define AVDRL_COMMON_RL_GAE_H_

#include <vector>

#include "common/rl/rollout.h"

namespace avdrl::rl {

// Writes T x E advantages and returns (step-major, like the batch). Accumulates in double.
// REQUIRES: ValidateRolloutBatch(batch, false) is OK.
void ComputeGae(const RolloutBatch& batch, double gamma, double gae_lambda,
                std::vector<float>* advantages, std::vector<float>* returns);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_GAE_H_
