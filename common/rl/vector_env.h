// VectorEnv: what the rollout collector steps. E environment copies with auto-reset; SimVectorEnv
// adapts sim::VecEnv, tests use small synthetic tasks.
#ifndef AVDRL_COMMON_RL_VECTOR_ENV_H_
#define AVDRL_COMMON_RL_VECTOR_ENV_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "common/sim/vec_env.h"

namespace avdrl::rl {

class VectorEnv {
 public:
  virtual ~VectorEnv() = default;

  virtual int num_envs() const = 0;
  // E x 35: each copy's current observation (after an episode ended: the new episode's first).
  virtual const float* observations() const = 0;
  // E x 35: for copies whose episode ended in the last Step, its last observation.
  virtual const float* final_observations() const = 0;
  // actions: E x 2, already clipped to [-1, 1]. One entry per copy in the other arrays.
  virtual void Step(const float* actions, float* rewards, uint8_t* terminated,
                    uint8_t* truncated) = 0;
  // Episodes that ended in the last Step.
  virtual const std::vector<sim::FinishedEpisode>& finished() const = 0;
};

// The highway simulator's VecEnv. Not thread-safe.
class SimVectorEnv : public VectorEnv {
 public:
  // Copy i is reset with seed_base + i. `params` must outlive this object.
  SimVectorEnv(const sim::SimParams* params, int num_envs, uint64_t seed_base)
      : env_(params, num_envs, seed_base) {}

  int num_envs() const override { return env_.num_envs(); }
  const float* observations() const override { return env_.observations(); }
  const float* final_observations() const override { return env_.final_observations(); }
  void Step(const float* actions, float* rewards, uint8_t* terminated, uint8_t* truncated) override {
    env_.Step(actions, rewards, terminated, truncated);
  }
  const std::vector<sim::FinishedEpisode>& finished() const override { return env_.finished(); }

  const sim::VecEnv& vec_env() const { return env_; }

 private:
  sim::VecEnv env_;
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_VECTOR_ENV_H_
