// The imitation update (the paper's pre-training stage, section III-D): the student fits the
// expert's action mean and value on the batch's observations by mean-squared error,
//   loss = action_weight * mean_{b,d} (mu_s(b)_d - mu_e(b)_d)^2 + value_weight * mean_b (V_s(b) - V_e(b))^2
// in shuffled minibatches for num_epochs passes, with gradient-norm clipping and Adam. The
// expert's labels are in the batch (expert_means, expert_values). log_std is not trained here.
#ifndef AVDRL_COMMON_RL_IMITATION_H_
#define AVDRL_COMMON_RL_IMITATION_H_

#include <vector>

#include "common/nn/adam.h"
#include "common/nn/policy_net.h"
#include "common/rl/minibatch_gradient.h"
#include "common/rl/rollout.h"
#include "common/util/rng.h"
#include "proto/train.pb.h"

namespace avdrl::rl {

struct ImitationOptions {
  double learning_rate = 3e-4;
  int minibatch_size = 64;
  int num_epochs = 10;
  double action_weight = 1;
  double value_weight = 1;
  double max_grad_norm = 0.5;  // 0: no clipping
  int num_threads = 1;
  nn::AdamOptions adam;

  // REQUIRES: `config` passed ValidateRunConfig.
  static ImitationOptions FromProto(const proto::ImitationConfig& config);
};

struct ImitationMinibatch {
  int size = 0;
  std::vector<float> observations;   // n x 35
  std::vector<float> expert_means;   // n x 2
  std::vector<float> expert_values;  // n
};

struct ImitationLossSums {
  double action_se = 0;  // sum over samples and dims of (mu_s - mu_e)^2
  double value_se = 0;   // sum over samples of (V_s - V_e)^2
  void Add(const ImitationLossSums& o) {
    action_se += o.action_se;
    value_se += o.value_se;
  }
};

// Per-sample loss on samples [begin, end) given the student's outputs on them: adds the squared
// errors into *sums and writes the scaled gradients (inv_minibatch = 1 / minibatch size).
template <typename T>
void ImitationSampleLoss(double action_weight, double value_weight, double inv_minibatch,
                         const ImitationMinibatch& mb, int begin, int end,
                         const nn::PolicyOutputs<T>& outputs, nn::Matrix<T>* d_mean,
                         nn::Matrix<T>* d_value, ImitationLossSums* sums);

// The whole minibatch loss, single-threaded (the gradient checks' oracle); adds its gradient into
// *grad when not null.
template <typename T>
double ImitationMinibatchLoss(const nn::PolicyNet<T>& net, const T* params,
                              const ImitationMinibatch& mb, double action_weight,
                              double value_weight, std::vector<T>* grad);

struct ImitationStats {
  double learning_rate = 0;
  double loss = 0;        // means over the minibatches
  double action_mse = 0;  // mean_{b,d} (mu_s - mu_e)^2, before each step
  double value_mse = 0;
  double grad_norm = 0;   // before clipping
  int minibatches = 0;
  int skipped_steps = 0;  // minibatches not stepped on: their loss or gradient was not finite
};

// Not thread-safe (owns its worker threads and scratch).
class ImitationUpdater {
 public:
  // `net` (the student) must outlive the updater.
  ImitationUpdater(const nn::PolicyNet<float>* net, const ImitationOptions& options);

  // REQUIRES: ValidateRolloutBatch(batch, true) is OK.
  ImitationStats Update(const RolloutBatch& batch, std::vector<float>* params, nn::Adam* adam,
                        Rng* rng);

  const ImitationOptions& options() const { return options_; }

 private:
  const nn::PolicyNet<float>* net_;
  ImitationOptions options_;
  MinibatchGradient gradient_;
  std::vector<ImitationLossSums> part_sums_;
  ImitationMinibatch mb_;
  std::vector<float> grad_;
  std::vector<int64_t> permutation_;
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_IMITATION_H_
