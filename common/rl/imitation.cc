#include "common/rl/imitation.h"

#include <algorithm>

#include "common/nn/check.h"
#include "common/rl/ppo.h"

namespace avdrl::rl {

ImitationOptions ImitationOptions::FromProto(const proto::ImitationConfig& c) {
  ImitationOptions o;
  o.learning_rate = c.learning_rate();
  o.minibatch_size = c.minibatch_size();
  o.num_epochs = c.num_epochs();
  o.action_weight = c.action_weight();
  o.value_weight = c.value_weight();
  o.max_grad_norm = c.max_grad_norm();
  o.num_threads = c.num_threads();
  o.adam = nn::AdamOptions{c.adam_beta1(), c.adam_beta2(), c.adam_eps()};
  return o;
}

template <typename T>
void ImitationSampleLoss(double action_weight, double value_weight, double inv_minibatch,
                         const ImitationMinibatch& mb, int begin, int end,
                         const nn::PolicyOutputs<T>& outputs, nn::Matrix<T>* d_mean,
                         nn::Matrix<T>* d_value, ImitationLossSums* sums) {
  const int dim = static_cast<int>(outputs.mean.rows());
  AVDRL_CHECK(outputs.batch() == end - begin && dim == kActionDim);
  // mean over b and d: 1 / (n * dim); the derivative of x^2 is 2x.
  const T action_scale = static_cast<T>(2.0 * action_weight * inv_minibatch / dim);
  const T value_scale = static_cast<T>(2.0 * value_weight * inv_minibatch);
  for (int i = begin; i < end; ++i) {
    const int c = i - begin;
    for (int d = 0; d < dim; ++d) {
      const T err = outputs.mean(d, c) - static_cast<T>(mb.expert_means[2 * i + d]);
      sums->action_se += static_cast<double>(err * err);
      (*d_mean)(d, c) = action_scale * err;
    }
    const T err = outputs.value(0, c) - static_cast<T>(mb.expert_values[i]);
    sums->value_se += static_cast<double>(err * err);
    (*d_value)(0, c) = value_scale * err;
  }
}

template <typename T>
double ImitationMinibatchLoss(const nn::PolicyNet<T>& net, const T* params,
                              const ImitationMinibatch& mb, double action_weight,
                              double value_weight, std::vector<T>* grad) {
  const double inv_n = 1.0 / mb.size;
  nn::PolicyNetCache<T> cache;
  std::vector<T> obs(mb.observations.begin(), mb.observations.end());
  net.Forward(params, obs.data(), mb.size, &cache);
  nn::Matrix<T> d_mean(kActionDim, mb.size), d_value(1, mb.size);
  ImitationLossSums sums;
  ImitationSampleLoss(action_weight, value_weight, inv_n, mb, 0, mb.size, cache.outputs, &d_mean,
                      &d_value, &sums);
  if (grad != nullptr) net.Backward(params, d_mean, d_value, &cache, grad->data());
  return action_weight * sums.action_se * inv_n / kActionDim + value_weight * sums.value_se * inv_n;
}

ImitationUpdater::ImitationUpdater(const nn::PolicyNet<float>* net,
                                   const ImitationOptions& options)
    : net_(net), options_(options), gradient_(net, options.num_threads),
      part_sums_(static_cast<size_t>(options.num_threads)) {}

ImitationStats ImitationUpdater::Update(const RolloutBatch& batch, std::vector<float>* params,
                                        nn::Adam* adam, Rng* rng) {
  AVDRL_CHECK(static_cast<int64_t>(params->size()) == net_->num_params());
  ImitationStats stats;
  stats.learning_rate = options_.learning_rate;
  const int64_t total = batch.size();
  double loss_sum = 0, action_sum = 0, value_sum = 0, norm_sum = 0;
  for (int epoch = 0; epoch < options_.num_epochs; ++epoch) {
    RandomPermutation(total, rng, &permutation_);
    for (int64_t start = 0; start < total; start += options_.minibatch_size) {
      const int n = static_cast<int>(std::min<int64_t>(options_.minibatch_size, total - start));
      mb_.size = n;
      mb_.observations.resize(static_cast<size_t>(n) * kObsSize);
      mb_.expert_means.resize(static_cast<size_t>(n) * kActionDim);
      mb_.expert_values.resize(n);
      for (int i = 0; i < n; ++i) {
        const int64_t k = permutation_[start + i];
        std::copy_n(batch.observations.data() + k * kObsSize, kObsSize,
                    mb_.observations.data() + static_cast<int64_t>(i) * kObsSize);
        mb_.expert_means[2 * i] = batch.expert_means[2 * k];
        mb_.expert_means[2 * i + 1] = batch.expert_means[2 * k + 1];
        mb_.expert_values[i] = batch.expert_values[k];
      }
      const double inv_n = 1.0 / n;
      for (ImitationLossSums& s : part_sums_) s = ImitationLossSums();
      gradient_.Compute(
          params->data(), mb_.observations.data(), n,
          [&](int part, int begin, int end, const nn::PolicyOutputs<float>& out,
              nn::Matrix<float>* d_mean, nn::Matrix<float>* d_value, float* /*grad*/) {
            ImitationSampleLoss(options_.action_weight, options_.value_weight, inv_n, mb_, begin,
                                end, out, d_mean, d_value, &part_sums_[part]);
          },
          &grad_);
      ImitationLossSums sums;
      for (const ImitationLossSums& s : part_sums_) sums.Add(s);
      const double action_mse = sums.action_se * inv_n / kActionDim;
      const double value_mse = sums.value_se * inv_n;
      action_sum += action_mse;
      value_sum += value_mse;
      loss_sum += options_.action_weight * action_mse + options_.value_weight * value_mse;
      ++stats.minibatches;
      // As in PPO: a minibatch with a non-finite loss or gradient is not stepped on.
      const double norm = ClipGradientNorm(options_.max_grad_norm, &grad_);
      if (!std::isfinite(norm) || !std::isfinite(action_mse) || !std::isfinite(value_mse)) {
        ++stats.skipped_steps;
        continue;
      }
      norm_sum += norm;
      adam->Step(grad_.data(), options_.learning_rate, params->data());
    }
  }
  const double m = std::max(stats.minibatches, 1);
  stats.loss = loss_sum / m;
  stats.action_mse = action_sum / m;
  stats.value_mse = value_sum / m;
  stats.grad_norm = norm_sum / std::max(stats.minibatches - stats.skipped_steps, 1);
  return stats;
}

template void ImitationSampleLoss<float>(double, double, double, const ImitationMinibatch&, int,
                                         int, const nn::PolicyOutputs<float>&, nn::Matrix<float>*,
                                         nn::Matrix<float>*, ImitationLossSums*);
template void ImitationSampleLoss<double>(double, double, double, const ImitationMinibatch&, int,
                                          int, const nn::PolicyOutputs<double>&,
                                          nn::Matrix<double>*, nn::Matrix<double>*,
                                          ImitationLossSums*);
template double ImitationMinibatchLoss<float>(const nn::PolicyNet<float>&, const float*,
                                              const ImitationMinibatch&, double, double,
                                              std::vector<float>*);
template double ImitationMinibatchLoss<double>(const nn::PolicyNet<double>&, const double*,
                                               const ImitationMinibatch&, double, double,
                                               std::vector<double>*);

}  // namespace avdrl::rl
