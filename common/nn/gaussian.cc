#include "common/nn/gaussian.h"

#include <cmath>
#include <numbers>

#include "common/nn/random.h"

namespace avdrl::nn {
namespace {

template <typename T>
T LogProb(const T* mean, const T* log_std, const T* action, int dim) {
  // math.log(math.sqrt(2 * math.pi)), as PyTorch's Normal.log_prob writes it.
  const T log_sqrt_2pi = static_cast<T>(std::log(std::sqrt(2.0 * std::numbers::pi)));
  T sum = 0;
  for (int d = 0; d < dim; ++d) {
    const T sigma = std::exp(log_std[d]);
    const T var = sigma * sigma;
    const T diff = action[d] - mean[d];
    sum += -(diff * diff) / (T(2) * var) - log_std[d] - log_sqrt_2pi;
  }
  return sum;
}

}  // namespace

float GaussianLogProb(const float* mean, const float* log_std, const float* action, int dim) {
  return LogProb(mean, log_std, action, dim);
}

double GaussianLogProb(const double* mean, const double* log_std, const double* action, int dim) {
  return LogProb(mean, log_std, action, dim);
}

template <typename T>
void GaussianLogProbGrad(const T* mean, const T* log_std, const T* action, int dim, T* d_mean,
                         T* d_log_std) {
  for (int d = 0; d < dim; ++d) {
    const T sigma = std::exp(log_std[d]);
    const T var = sigma * sigma;
    const T diff = action[d] - mean[d];
    d_mean[d] = diff / var;
    d_log_std[d] = diff * diff / var - T(1);
  }
}

template <typename T>
T GaussianEntropy(const T* log_std, int dim) {
  const T per_dim = static_cast<T>(0.5 + std::log(std::sqrt(2.0 * std::numbers::pi)));
  T sum = 0;
  for (int d = 0; d < dim; ++d) sum += per_dim + log_std[d];
  return sum;
}

void SampleGaussian(const float* mean, const float* log_std, int dim, Rng* rng,
                    float* action) {
  for (int d = 0; d < dim; ++d) {
    const float z = static_cast<float>(StandardNormal(rng));
    action[d] = mean[d] + std::exp(log_std[d]) * z;
  }
}

void SampleActions(const PolicyOutputs<float>& out, bool deterministic, Rng* rngs,
                   float* actions, float* log_probs) {
  const int dim = static_cast<int>(out.mean.rows());
  for (int b = 0; b < out.batch(); ++b) {
    const float* mean = out.mean.col(b).data();
    float* action = actions + static_cast<int64_t>(b) * dim;
    if (deterministic) {
      for (int d = 0; d < dim; ++d) action[d] = mean[d];
    } else {
      SampleGaussian(mean, out.log_std.data(), dim, &rngs[b], action);
    }
    log_probs[b] = GaussianLogProb(mean, out.log_std.data(), action, dim);
  }
}

template void GaussianLogProbGrad<float>(const float*, const float*, const float*, int, float*,
                                         float*);
template void GaussianLogProbGrad<double>(const double*, const double*, const double*, int,
                                          double*, double*);
template float GaussianEntropy<float>(const float*, int);
template double GaussianEntropy<double>(const double*, int);

}  // namespace avdrl::nn
