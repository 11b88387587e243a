#include "common/rl/gae.h"

namespace avdrl::rl {

void ComputeGae(const RolloutBatch& batch, double gamma, double gae_lambda,
                std::vector<float>* advantages, std::vector<float>* returns) {
  const int steps = batch.num_steps;
  const int envs = batch.num_envs;
  advantages->resize(batch.size());
  returns->resize(batch.size());
  for (int e = 0; e < envs; ++e) {
    double next_advantage = 0;
    double next_value = batch.last_values[e];
    for (int t = steps - 1; t >= 0; --t) {
      const int64_t k = int64_t{t} * envs + e;
      const bool terminated = batch.terminated[k] != 0;
      const bool truncated = batch.truncated[k] != 0 && !terminated;
      const bool ended = terminated || truncated;
      double bootstrap = next_value;
      if (terminated) bootstrap = 0;
      if (truncated) bootstrap = batch.final_values[k];
      const double value = batch.values[k];
      const double delta = batch.rewards[k] + gamma * bootstrap - value;
      const double advantage = delta + (ended ? 0.0 : gamma * gae_lambda * next_advantage);
      (*advantages)[k] = static_cast<float>(advantage);
      (*returns)[k] = static_cast<float>(advantage + value);
      next_advantage = advantage;
      next_value = value;
    }
  }
}

}  // namespace avdrl::rl
