// RolloutCollector: steps a VectorEnv for T steps with batched policy inference and fills a
// RolloutBatch (what an actor does, in one process).
//
// Each step: the acting policy's Infer on the E observations gives means and values; actions are
// sampled (env copy e from noise[e]) or the means when deterministic, stored unclipped with their
// log-probs, clipped to [-1, 1] for the environment; after the step, copies whose episode was
// truncated (and not terminated) get V(final observation) by the acting policy. After T steps the
// batch gets V(observation after the last step). With a labeling policy (imitation), every
// observation is also labelled with its action mean and value.
//
// Not thread-safe (owns scratch).
#ifndef AVDRL_COMMON_RL_COLLECTOR_H_
#define AVDRL_COMMON_RL_COLLECTOR_H_

#include <vector>

#include "common/nn/policy_net.h"
#include "common/rl/rollout.h"
#include "common/rl/vector_env.h"
#include "common/util/rng.h"

namespace avdrl::rl {

// A network with its parameters (not owned).
struct PolicyRef {
  const nn::PolicyNet<float>* net = nullptr;
  const float* params = nullptr;
};

class RolloutCollector {
 public:
  // Collects `steps` steps into *batch (resized; expert labels iff labeler != null) and appends
  // the episodes that ended to *episodes. `noise` holds one generator per env copy (unused when
  // deterministic). If labeler has the same net and params as acting, its outputs are reused.
  // When episode_steps is set, it gets the step (0..steps-1) each appended episode ended at.
  void Collect(VectorEnv* env, const PolicyRef& acting, const PolicyRef* labeler,
               bool deterministic, std::vector<Rng>* noise, int steps, RolloutBatch* batch,
               std::vector<sim::FinishedEpisode>* episodes, std::vector<int>* episode_steps = nullptr);

 private:
  nn::InferenceWorkspace<float> ws_;
  nn::PolicyOutputs<float> out_, label_out_, final_out_;
  std::vector<float> actions_, clipped_, log_probs_, rewards_, final_obs_;
  std::vector<uint8_t> terminated_, truncated_;
  std::vector<int> bootstrap_envs_;
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_COLLECTOR_H_
