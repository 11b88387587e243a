// The policy's diagonal Gaussian over actions (SB3 DiagGaussianDistribution): log-probabilities
// summed over the action dimensions, entropy, their gradients, and seeded sampling.
//
// Actions are sampled unclipped; ClipAction maps them into the simulator's [-1, 1] box for
// stepping, and the unclipped action is what is stored and scored (docs/training.md section 12.3).
// The float functions are out of line and used by actors and learner alike, so a stored
// behaviour log-prob and the learner's recomputation on the same weights are the same bits.
#ifndef AVDRL_COMMON_NN_GAUSSIAN_H_
#define AVDRL_COMMON_NN_GAUSSIAN_H_

#include <cstdint>

#include "common/nn/policy_net.h"
#include "common/util/rng.h"

namespace avdrl::nn {

inline constexpr float kActionLow = -1.0f;
inline constexpr float kActionHigh = 1.0f;

// log N(action; mean, diag(exp(log_std))^2) summed over `dim` dimensions:
//   sum_d -(a_d - mu_d)^2 / (2 sigma_d^2) - log_std_d - log(sqrt(2 pi)),  sigma_d = exp(log_std_d)
// (PyTorch's Normal.log_prob, term by term).
float GaussianLogProb(const float* mean, const float* log_std, const float* action, int dim);
double GaussianLogProb(const double* mean, const double* log_std, const double* action, int dim);

// Gradients of GaussianLogProb: d/dmu_d = (a_d - mu_d) / sigma_d^2 into d_mean[d], and
// d/dlog_std_d = (a_d - mu_d)^2 / sigma_d^2 - 1 into d_log_std[d] (both overwritten).
template <typename T>
void GaussianLogProbGrad(const T* mean, const T* log_std, const T* action, int dim, T* d_mean,
                         T* d_log_std);

// sum_d 0.5 + log(sqrt(2 pi)) + log_std_d; its gradient with respect to each log_std_d is 1.
template <typename T>
T GaussianEntropy(const T* log_std, int dim);

// action_d = mean_d + exp(log_std_d) * z_d, z_d = StandardNormal(rng) for d = 0, 1, ... in order.
void SampleGaussian(const float* mean, const float* log_std, int dim, Rng* rng,
                    float* action);

inline float ClipAction(float a) { return a < kActionLow ? kActionLow : (a > kActionHigh ? kActionHigh : a); }

// For each sample b of a batch's outputs: the action (B x action_dim row-major, unclipped) is
// the mean when `deterministic`, else drawn from rngs[b]; log_probs[b] is its log-probability.
// REQUIRES: rngs has out.batch() generators unless deterministic (then it may be null).
void SampleActions(const PolicyOutputs<float>& out, bool deterministic, Rng* rngs,
                   float* actions, float* log_probs);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_GAUSSIAN_H_
