#include "common/sim/vec_env.h"

#include <algorithm>

namespace avdrl::sim {

VecEnv::VecEnv(const SimParams* params, int num_envs, uint64_t seed)
    : obs_(static_cast<size_t>(num_envs) * kObsSize, 0.0f),
      final_obs_(static_cast<size_t>(num_envs) * kObsSize, 0.0f),
      ttc_(num_envs, 0.0f) {
  envs_.reserve(num_envs);
  for (int i = 0; i < num_envs; ++i) {
    envs_.emplace_back(params);
    envs_.back().Reset(seed + static_cast<uint64_t>(i));
    envs_.back().Observe(&obs_[static_cast<size_t>(i) * kObsSize]);
  }
}

void VecEnv::Step(const float* actions, float* rewards, uint8_t* terminated, uint8_t* truncated) {
  finished_.clear();
  for (int i = 0; i < num_envs(); ++i) {
    HighwayEnv& env = envs_[i];
    const StepResult r = env.Step({actions[2 * i], actions[2 * i + 1]});
    rewards[i] = static_cast<float>(r.reward);
    terminated[i] = r.terminated;
    truncated[i] = r.truncated;
    ttc_[i] = static_cast<float>(r.ttc_s);
    float* obs = &obs_[static_cast<size_t>(i) * kObsSize];
    env.Observe(obs);
    if (r.terminated || r.truncated) {
      std::copy(obs, obs + kObsSize, &final_obs_[static_cast<size_t>(i) * kObsSize]);
      finished_.push_back({i, env.stats()});
      env.ResetNext();
      env.Observe(obs);
    }
  }
}

}  // namespace avdrl::sim
