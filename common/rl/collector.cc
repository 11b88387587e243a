#include "common/rl/collector.h"

#include <algorithm>

#include "common/nn/check.h"
#include "common/nn/gaussian.h"

namespace avdrl::rl {

void RolloutCollector::Collect(VectorEnv* env, const PolicyRef& acting, const PolicyRef* labeler,
                               bool deterministic, std::vector<Rng>* noise, int steps,
                               RolloutBatch* batch, std::vector<sim::FinishedEpisode>* episodes,
                               std::vector<int>* episode_steps) {
  const int envs = env->num_envs();
  AVDRL_CHECK(deterministic || static_cast<int>(noise->size()) == envs);
  const bool label = labeler != nullptr;
  const bool same_labeler =
      label && labeler->net == acting.net && labeler->params == acting.params;
  batch->Resize(steps, envs, label);
  actions_.resize(static_cast<size_t>(envs) * kActionDim);
  clipped_.resize(actions_.size());
  log_probs_.resize(envs);
  rewards_.resize(envs);
  terminated_.resize(envs);
  truncated_.resize(envs);
  for (int t = 0; t < steps; ++t) {
    const float* obs = env->observations();
    const int64_t base = int64_t{t} * envs;
    acting.net->Infer(acting.params, obs, envs, &ws_, &out_);
    nn::SampleActions(out_, deterministic, deterministic ? nullptr : noise->data(),
                      actions_.data(), log_probs_.data());
    std::copy_n(obs, static_cast<size_t>(envs) * kObsSize,
                batch->observations.data() + base * kObsSize);
    std::copy(actions_.begin(), actions_.end(), batch->actions.begin() + base * kActionDim);
    std::copy(log_probs_.begin(), log_probs_.end(), batch->log_probs.begin() + base);
    std::copy_n(out_.value.data(), envs, batch->values.data() + base);
    if (label) {
      const nn::PolicyOutputs<float>* labels = &out_;
      if (!same_labeler) {
        labeler->net->Infer(labeler->params, obs, envs, &ws_, &label_out_);
        labels = &label_out_;
      }
      std::copy_n(labels->mean.data(), static_cast<size_t>(envs) * kActionDim,
                  batch->expert_means.data() + base * kActionDim);
      std::copy_n(labels->value.data(), envs, batch->expert_values.data() + base);
    }
    for (size_t k = 0; k < actions_.size(); ++k) clipped_[k] = nn::ClipAction(actions_[k]);
    env->Step(clipped_.data(), rewards_.data(), terminated_.data(), truncated_.data());
    bootstrap_envs_.clear();
    for (int e = 0; e < envs; ++e) {
      batch->rewards[base + e] = rewards_[e];
      batch->terminated[base + e] = terminated_[e];
      batch->truncated[base + e] = truncated_[e];
      batch->final_values[base + e] = 0.0f;
      if (truncated_[e] && !terminated_[e]) bootstrap_envs_.push_back(e);
    }
    if (!bootstrap_envs_.empty()) {
      const int n = static_cast<int>(bootstrap_envs_.size());
      final_obs_.resize(static_cast<size_t>(n) * kObsSize);
      for (int k = 0; k < n; ++k) {
        std::copy_n(env->final_observations() + int64_t{bootstrap_envs_[k]} * kObsSize, kObsSize,
                    final_obs_.data() + int64_t{k} * kObsSize);
      }
      acting.net->Infer(acting.params, final_obs_.data(), n, &ws_, &final_out_);
      for (int k = 0; k < n; ++k) batch->final_values[base + bootstrap_envs_[k]] = final_out_.value(0, k);
    }
    const std::vector<sim::FinishedEpisode>& done = env->finished();
    episodes->insert(episodes->end(), done.begin(), done.end());
    if (episode_steps != nullptr) episode_steps->insert(episode_steps->end(), done.size(), t);
  }
  acting.net->Infer(acting.params, env->observations(), envs, &ws_, &out_);
  std::copy_n(out_.value.data(), envs, batch->last_values.data());
}

}  // namespace avdrl::rl
