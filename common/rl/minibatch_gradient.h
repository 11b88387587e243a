// MinibatchGradient: the gradient of a loss that is a sum over the samples of a minibatch (plus
// terms the caller adds itself), computed over the cores. The minibatch's samples are split into
// contiguous parts, one per thread (PartRunner), each part runs forward and backward in chunks of
// at most kGradientChunk samples into its own gradient vector, and the parts' vectors are added in
// part order. Results are deterministic for a given (minibatch size, number of threads).
//
// Not thread-safe; owns its threads and scratch.
#ifndef AVDRL_COMMON_RL_MINIBATCH_GRADIENT_H_
#define AVDRL_COMMON_RL_MINIBATCH_GRADIENT_H_

#include <functional>
#include <memory>
#include <vector>

#include "common/nn/policy_net.h"
#include "common/rl/parallel.h"

namespace avdrl::rl {

// Forward/backward chunk: small enough that a chunk's activations stay in the L2 cache.
inline constexpr int kGradientChunk = 64;

class MinibatchGradient {
 public:
  // For samples [begin, end) of the minibatch, given the network's outputs on them, writes the
  // loss's gradients with respect to the outputs into d_mean (action_dim x n) and d_value (1 x n)
  // (both already sized), adds the gradient with respect to log_std (if any) into
  // grad[net.log_std_offset() ...], and accumulates whatever statistics it keeps for `part`.
  using ChunkLoss = std::function<void(int part, int begin, int end,
                                       const nn::PolicyOutputs<float>& outputs,
                                       nn::Matrix<float>* d_mean, nn::Matrix<float>* d_value,
                                       float* grad)>;

  // `net` must outlive this object. REQUIRES: num_threads >= 1.
  MinibatchGradient(const nn::PolicyNet<float>* net, int num_threads);

  int num_parts() const { return runner_.num_parts(); }

  // observations: n x 35. Overwrites *grad (num_params) with the sum of the parts' gradients.
  void Compute(const float* params, const float* observations, int n, const ChunkLoss& loss,
               std::vector<float>* grad);

  // The range of samples part `part` of `num_parts` takes out of n.
  static void PartRange(int n, int part, int num_parts, int* begin, int* end);

 private:
  struct Part {
    nn::PolicyNetCache<float> cache;
    std::vector<float> grad;
    nn::Matrix<float> d_mean, d_value;
  };

  const nn::PolicyNet<float>* net_;
  PartRunner runner_;
  std::vector<Part> parts_;
};

// Scales grad to L2 norm max_norm when its norm exceeds it (PyTorch's clip_grad_norm_: scale
// max_norm / (norm + 1e-6)); max_norm <= 0 turns clipping off. Returns the norm before clipping.
double ClipGradientNorm(double max_norm, std::vector<float>* grad);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_MINIBATCH_GRADIENT_H_
