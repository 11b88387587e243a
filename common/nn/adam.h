// Adam over one flat float parameter vector, step for step PyTorch's torch.optim.Adam
// (amsgrad off, no weight decay):
//   m = beta1 m + (1 - beta1) g;  v = beta2 v + (1 - beta2) g^2;  t += 1
//   p -= lr / (1 - beta1^t) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
// Not thread-safe.
#ifndef AVDRL_COMMON_NN_ADAM_H_
#define AVDRL_COMMON_NN_ADAM_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"

namespace avdrl::nn {

struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-5;  // SB3's PPO setting (PyTorch's default is 1e-8)
};

class Adam {
 public:
  Adam(int64_t num_params, const AdamOptions& options);

  // One step with gradient `grad` (num_params floats) and learning rate `lr` on `params`.
  void Step(const float* grad, double lr, float* params);

  int64_t step() const { return step_; }
  const std::vector<float>& m() const { return m_; }
  const std::vector<float>& v() const { return v_; }
  const AdamOptions& options() const { return options_; }

  // Restores saved moments (from a checkpoint). InvalidArgument on a size mismatch or a negative
  // step count.
  absl::Status Restore(std::vector<float> m, std::vector<float> v, int64_t step);
  // Back to the initial state (zero moments, step 0).
  void Reset();

 private:
  AdamOptions options_;
  std::vector<float> m_;  // first moment (num_params)
  std::vector<float> v_;  // second moment (num_params)
  int64_t step_ = 0;
};

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_ADAM_H_
