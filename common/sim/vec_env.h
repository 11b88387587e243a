// VecEnv: E copies of HighwayEnv stepped together, with auto-reset, writing observations into one
// contiguous E x 7 x 5 float buffer for batched inference. Copy i is seeded with seed + i.
//
// After Step(), observations() holds each copy's next observation: for a copy whose episode just
// ended (terminated or truncated) that is the first observation of its new episode, and the last
// observation of the ended episode is in final_observations() (for bootstrapping truncations).
// Not thread-safe.
#ifndef AVDRL_COMMON_SIM_VEC_ENV_H_
#define AVDRL_COMMON_SIM_VEC_ENV_H_

#include <cstdint>
#include <vector>

#include "common/sim/env.h"

namespace avdrl::sim {

struct FinishedEpisode {
  int env = 0;  // copy index
  EpisodeStats stats;
};

class VecEnv {
 public:
  // REQUIRES: num_envs >= 1; `params` outlives the VecEnv.
  VecEnv(const SimParams* params, int num_envs, uint64_t seed);

  int num_envs() const { return static_cast<int>(envs_.size()); }

  // Steps every copy with actions[2 i], actions[2 i + 1] = (throttle, steering) of copy i.
  // rewards, terminated and truncated get one entry per copy.
  void Step(const float* actions, float* rewards, uint8_t* terminated, uint8_t* truncated);

  const float* observations() const { return obs_.data(); }        // E x 35
  const float* final_observations() const { return final_obs_.data(); }  // E x 35
  const std::vector<float>& ttc_s() const { return ttc_; }           // after the last Step

  // Episodes that ended during the last Step().
  const std::vector<FinishedEpisode>& finished() const { return finished_; }

  const HighwayEnv& env(int i) const { return envs_[i]; }
  HighwayEnv& mutable_env(int i) { return envs_[i]; }

  // Rewrites observation row i from the current state of copy i (after editing it by hand).
  void RefreshObservation(int i) { envs_[i].Observe(&obs_[static_cast<size_t>(i) * kObsSize]); }

 private:
  std::vector<HighwayEnv> envs_;
  std::vector<float> obs_;
  std::vector<float> final_obs_;
  std::vector<float> ttc_;
  std::vector<FinishedEpisode> finished_;
};

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_VEC_ENV_H_
