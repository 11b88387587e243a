// PointEnv: a small continuous-control task for the learning tests. A point at p in the plane
// must reach a target g: the action a in [-1, 1]^2 moves it by kStepM * a per step, the reward is
// -|g - p| per step, leaving the [-kWallM, kWallM]^2 box terminates the episode with reward
// kWallReward, and an episode is truncated after kEpisodeSteps steps. Observation row 0 (the ego)
// is [1, p_x, p_y, g_x - p_x, g_y - p_y]; row 1 is [1, g_x, g_y, 0, 0]; rows 2-6 are absent.
//
// A random policy returns about -15; driving straight at the target about -3.
#ifndef AVDRL_TESTS_COMMON_RL_POINT_ENV_H_
#define AVDRL_TESTS_COMMON_RL_POINT_ENV_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "common/rl/vector_env.h"
#include "common/util/rng.h"

namespace avdrl::testing {

class PointEnv : public rl::VectorEnv {
 public:
  static constexpr double kStepM = 0.1;
  static constexpr double kStartM = 0.8;   // p, g ~ U(-kStartM, kStartM)^2
  static constexpr double kWallM = 1.2;
  static constexpr double kWallReward = -5.0;
  static constexpr int kEpisodeSteps = 20;

  PointEnv(int num_envs, uint64_t seed)
      : n_(num_envs), rng_(seed), p_(2 * num_envs), g_(2 * num_envs), steps_(num_envs),
        returns_(num_envs), obs_(35 * num_envs, 0.0f), final_obs_(35 * num_envs, 0.0f) {
    for (int e = 0; e < n_; ++e) Reset(e);
  }

  int num_envs() const override { return n_; }
  const float* observations() const override { return obs_.data(); }
  const float* final_observations() const override { return final_obs_.data(); }
  const std::vector<sim::FinishedEpisode>& finished() const override { return finished_; }

  void Step(const float* actions, float* rewards, uint8_t* terminated, uint8_t* truncated) override {
    finished_.clear();
    for (int e = 0; e < n_; ++e) {
      p_[2 * e] += kStepM * std::clamp(actions[2 * e], -1.0f, 1.0f);
      p_[2 * e + 1] += kStepM * std::clamp(actions[2 * e + 1], -1.0f, 1.0f);
      ++steps_[e];
      const bool out = std::abs(p_[2 * e]) > kWallM || std::abs(p_[2 * e + 1]) > kWallM;
      const double dist = std::hypot(g_[2 * e] - p_[2 * e], g_[2 * e + 1] - p_[2 * e + 1]);
      rewards[e] = static_cast<float>(out ? kWallReward : -dist);
      returns_[e] += rewards[e];
      terminated[e] = out;
      truncated[e] = !out && steps_[e] >= kEpisodeSteps;
      Observe(e, &obs_[35 * e]);
      if (terminated[e] || truncated[e]) {
        std::copy_n(&obs_[35 * e], 35, &final_obs_[35 * e]);
        sim::FinishedEpisode f;
        f.env = e;
        f.stats.episode_return = returns_[e];
        f.stats.length = steps_[e];
        f.stats.crashed = out;
        finished_.push_back(f);
        Reset(e);
      }
    }
  }

 private:
  void Reset(int e) {
    for (int k = 0; k < 2; ++k) {
      p_[2 * e + k] = rng_.Uniform(-kStartM, kStartM);
      g_[2 * e + k] = rng_.Uniform(-kStartM, kStartM);
    }
    steps_[e] = 0;
    returns_[e] = 0;
    Observe(e, &obs_[35 * e]);
  }
  void Observe(int e, float* o) const {
    std::fill(o, o + 35, 0.0f);
    o[0] = 1;
    o[1] = static_cast<float>(p_[2 * e]);
    o[2] = static_cast<float>(p_[2 * e + 1]);
    o[3] = static_cast<float>(g_[2 * e] - p_[2 * e]);
    o[4] = static_cast<float>(g_[2 * e + 1] - p_[2 * e + 1]);
    o[5] = 1;
    o[6] = static_cast<float>(g_[2 * e]);
    o[7] = static_cast<float>(g_[2 * e + 1]);
  }

  int n_;
  Rng rng_;
  std::vector<double> p_, g_;
  std::vector<int> steps_;
  std::vector<double> returns_;
  std::vector<float> obs_, final_obs_;
  std::vector<sim::FinishedEpisode> finished_;
};

}  // namespace avdrl::testing

#endif  // AVDRL_TESTS_COMMON_RL_POINT_ENV_H_
