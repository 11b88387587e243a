// The PPO update (Stable-Baselines3's PPO.train, docs/training.md sections 3 and 12): GAE over a
// rollout batch, then num_epochs passes over it in shuffled minibatches, each a step of Adam on
//   loss = policy_loss + ent_coef * (-entropy) + vf_coef * value_loss
//   policy_loss = -mean(min(A r, A clip(r, 1 - eps, 1 + eps))),  r = exp(log pi(a|s) - log pi_old)
//   value_loss  = mean((R - V')^2),  V' = V, or V_old + clip(V - V_old, -eps_vf, eps_vf)
// with per-minibatch advantage normalisation, global gradient-norm clipping and target-KL early
// stopping (approx_kl = mean((r - 1) - log r) > 1.5 target_kl stops before that minibatch's step).
//
// avdrl-train and the distributed learner both call PpoUpdater::Update on a RolloutBatch.
#ifndef AVDRL_COMMON_RL_PPO_H_
#define AVDRL_COMMON_RL_PPO_H_

#include <cstdint>
#include <vector>

#include "common/nn/adam.h"
#include "common/nn/policy_net.h"
#include "common/rl/minibatch_gradient.h"
#include "common/rl/rollout.h"
#include "common/util/rng.h"
#include "proto/train.pb.h"

namespace avdrl::rl {

// The loss's settings (a typed copy of the validated PpoConfig).
struct PpoLossOptions {
  double clip_range = 0.2;
  double clip_range_vf = 0;  // 0: no value clipping
  double ent_coef = 0;
  double vf_coef = 0.5;
};

struct PpoOptions {
  PpoLossOptions loss;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  bool normalize_advantage = true;
  double max_grad_norm = 0.5;  // 0: no clipping
  double target_kl = 0;        // 0: no early stopping
  int minibatch_size = 64;
  int num_epochs = 10;
  int num_threads = 1;
  double learning_rate = 3e-4;
  proto::LearningRateSchedule learning_rate_schedule = proto::LR_CONSTANT;
  nn::AdamOptions adam;

  // REQUIRES: `config` passed ValidateRunConfig.
  static PpoOptions FromProto(const proto::PpoConfig& config);
};

// The learning rate of an update that follows `env_steps` collected steps out of `total_env_steps`
// (SB3: progress_remaining = 1 - env_steps / total_env_steps, counted after the rollout).
double PpoLearningRate(const PpoOptions& options, int64_t env_steps, int64_t total_env_steps);

// A minibatch gathered from a rollout batch (contiguous, n samples).
struct PpoMinibatch {
  int size = 0;
  std::vector<float> observations;   // n x 35
  std::vector<float> actions;        // n x 2 (unclipped)
  std::vector<float> old_log_probs;  // n
  std::vector<float> old_values;     // n
  std::vector<float> advantages;     // n, normalised when the options say so
  std::vector<float> returns;        // n
};

// Per-sample sums of the loss terms over some samples (divide by the minibatch size for means).
struct PpoLossSums {
  double policy_loss = 0;    // sum of -min(A r, A clip(r))
  double value_loss = 0;     // sum of (R - V')^2
  double approx_kl = 0;      // sum of (r - 1) - log r
  double clipped = 0;        // count of |r - 1| > clip_range
  double max_abs_ratio_deviation = 0;  // max |r - 1|
  void Add(const PpoLossSums& o);
};

// The per-sample part of the loss on samples [begin, end) of `mb`, given the network's outputs on
// them: adds the terms into *sums and writes d(loss)/d(mean) (action_dim x n), d(loss)/d(value)
// (1 x n) and adds d(loss)/d(log_std) into d_log_std, all scaled by inv_minibatch (1 / minibatch
// size). The entropy term, which does not depend on the samples, is not included.
template <typename T>
void PpoSampleLoss(const PpoLossOptions& options, double inv_minibatch, const PpoMinibatch& mb,
                   int begin, int end, const nn::PolicyOutputs<T>& outputs, nn::Matrix<T>* d_mean,
                   nn::Matrix<T>* d_value, T* d_log_std, PpoLossSums* sums);

// The whole minibatch loss (sample terms + entropy), single-threaded: the oracle of the gradient
// checks. Adds its gradient into *grad when grad is not null.
template <typename T>
double PpoMinibatchLoss(const nn::PolicyNet<T>& net, const T* params, const PpoMinibatch& mb,
                        const PpoLossOptions& options, std::vector<T>* grad);

// (A - mean) / (std + 1e-8) with the unbiased standard deviation, when there are >= 2 values.
void NormalizeAdvantages(std::vector<float>* advantages);

// 1 - Var(returns - values) / Var(returns) (population variances); NaN when Var(returns) = 0.
double ExplainedVariance(const std::vector<float>& values, const std::vector<float>& returns);

struct PpoStats {
  double learning_rate = 0;
  double policy_loss = 0;         // means over the minibatches trained on
  double value_loss = 0;
  double entropy = 0;             // the Gaussian's entropy (nats, summed over action dims)
  double approx_kl = 0;
  double clip_fraction = 0;
  double grad_norm = 0;           // before clipping
  double explained_variance = 0;  // of the rollout's values for its returns
  double advantage_mean = 0;      // of the unnormalised GAE advantages
  double return_mean = 0;
  int minibatches = 0;
  int epochs = 0;                 // epochs started
  bool early_stopped = false;
  int skipped_steps = 0;          // minibatches not stepped on: their loss or gradient was not finite
  // max |r - 1| on the first minibatch of the first epoch: exactly 0 when the batch's log-probs
  // come from the current parameters (the reconstruction check of docs/training.md section 12.3).
  double first_minibatch_max_abs_ratio_deviation = 0;
};

// Not thread-safe (owns its worker threads and scratch).
class PpoUpdater {
 public:
  // `net` must outlive the updater.
  PpoUpdater(const nn::PolicyNet<float>* net, const PpoOptions& options);

  // One PPO update on `batch` at `learning_rate`: changes *params and *adam, draws the minibatch
  // permutations from *rng. REQUIRES: ValidateRolloutBatch(batch, false) is OK.
  PpoStats Update(const RolloutBatch& batch, double learning_rate, std::vector<float>* params,
                  nn::Adam* adam, Rng* rng);

  const PpoOptions& options() const { return options_; }

 private:
  void Gather(const RolloutBatch& batch, const int64_t* indices, int n);

  const nn::PolicyNet<float>* net_;
  PpoOptions options_;
  MinibatchGradient gradient_;
  std::vector<PpoLossSums> part_sums_;
  PpoMinibatch mb_;
  std::vector<float> advantages_, returns_, grad_;
  std::vector<int64_t> permutation_;
};

// A uniformly random permutation of 0..n-1 (Fisher-Yates, from the last element down, with
// rng->Integer). Shared by the updates so that the learner shuffles the same way.
void RandomPermutation(int64_t n, Rng* rng, std::vector<int64_t>* permutation);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_PPO_H_
