#include "common/rl/ppo.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/nn/check.h"
#include "common/nn/gaussian.h"
#include "common/rl/gae.h"

namespace avdrl::rl {
namespace {

// SB3: (advantages - mean) / (std + 1e-8).
constexpr double kAdvantageStdEps = 1e-8;

}  // namespace

PpoOptions PpoOptions::FromProto(const proto::PpoConfig& c) {
  PpoOptions o;
  o.loss.clip_range = c.clip_range();
  o.loss.clip_range_vf = c.clip_range_vf();
  o.loss.ent_coef = c.ent_coef();
  o.loss.vf_coef = c.vf_coef();
  o.gamma = c.gamma();
  o.gae_lambda = c.gae_lambda();
  o.normalize_advantage = c.normalize_advantage();
  o.max_grad_norm = c.max_grad_norm();
  o.target_kl = c.target_kl();
  o.minibatch_size = c.minibatch_size();
  o.num_epochs = c.num_epochs();
  o.num_threads = c.num_threads();
  o.learning_rate = c.learning_rate();
  o.learning_rate_schedule = c.learning_rate_schedule();
  o.adam = nn::AdamOptions{c.adam_beta1(), c.adam_beta2(), c.adam_eps()};
  return o;
}

double PpoLearningRate(const PpoOptions& options, int64_t env_steps, int64_t total_env_steps) {
  if (options.learning_rate_schedule == proto::LR_CONSTANT || total_env_steps <= 0) {
    return options.learning_rate;
  }
  const double remaining =
      1.0 - static_cast<double>(env_steps) / static_cast<double>(total_env_steps);
  return options.learning_rate * std::max(remaining, 0.0);
}

void PpoLossSums::Add(const PpoLossSums& o) {
  policy_loss += o.policy_loss;
  value_loss += o.value_loss;
  approx_kl += o.approx_kl;
  clipped += o.clipped;
  max_abs_ratio_deviation = std::max(max_abs_ratio_deviation, o.max_abs_ratio_deviation);
}

template <typename T>
void PpoSampleLoss(const PpoLossOptions& options, double inv_minibatch, const PpoMinibatch& mb,
                   int begin, int end, const nn::PolicyOutputs<T>& outputs, nn::Matrix<T>* d_mean,
                   nn::Matrix<T>* d_value, T* d_log_std, PpoLossSums* sums) {
  const int dim = static_cast<int>(outputs.mean.rows());
  AVDRL_CHECK(outputs.batch() == end - begin && dim == kActionDim);
  const T inv_n = static_cast<T>(inv_minibatch);
  const T eps = static_cast<T>(options.clip_range);
  const T eps_vf = static_cast<T>(options.clip_range_vf);
  const T vf_coef = static_cast<T>(options.vf_coef);
  const T* log_std = outputs.log_std.data();
  for (int i = begin; i < end; ++i) {
    const int c = i - begin;
    const T* mean = outputs.mean.col(c).data();
    T action[kActionDim];
    for (int d = 0; d < dim; ++d) action[d] = static_cast<T>(mb.actions[2 * i + d]);
    const T log_prob = nn::GaussianLogProb(mean, log_std, action, dim);
    const T log_ratio = log_prob - static_cast<T>(mb.old_log_probs[i]);
    const T ratio = std::exp(log_ratio);
    const T adv = static_cast<T>(mb.advantages[i]);
    const T surr1 = adv * ratio;
    const T clipped_ratio = std::clamp(ratio, T(1) - eps, T(1) + eps);
    const T surr2 = adv * clipped_ratio;
    sums->policy_loss += -static_cast<double>(std::min(surr1, surr2));
    sums->approx_kl += static_cast<double>((ratio - T(1)) - log_ratio);
    const double deviation = std::abs(static_cast<double>(ratio) - 1.0);
    if (deviation > options.clip_range) sums->clipped += 1;
    sums->max_abs_ratio_deviation = std::max(sums->max_abs_ratio_deviation, deviation);
    // d(-min)/d log_prob: through surr1 (= A r) unless the clipped term is the smaller one, whose
    // ratio is then outside the clip range and passes no gradient.
    const T d_log_prob = surr2 < surr1 ? T(0) : -inv_n * adv * ratio;
    T g_mean[kActionDim], g_log_std[kActionDim];
    nn::GaussianLogProbGrad(mean, log_std, action, dim, g_mean, g_log_std);
    for (int d = 0; d < dim; ++d) {
      (*d_mean)(d, c) = d_log_prob * g_mean[d];
      d_log_std[d] += d_log_prob * g_log_std[d];
    }
    // Value loss.
    const T value = outputs.value(0, c);
    const T old_value = static_cast<T>(mb.old_values[i]);
    T predicted = value;
    T d_predicted_d_value = T(1);
    if (options.clip_range_vf > 0) {
      const T delta = value - old_value;
      predicted = old_value + std::clamp(delta, -eps_vf, eps_vf);
      if (delta < -eps_vf || delta > eps_vf) d_predicted_d_value = T(0);
    }
    const T err = predicted - static_cast<T>(mb.returns[i]);
    sums->value_loss += static_cast<double>(err * err);
    (*d_value)(0, c) = vf_coef * T(2) * err * inv_n * d_predicted_d_value;
  }
}

template <typename T>
double PpoMinibatchLoss(const nn::PolicyNet<T>& net, const T* params, const PpoMinibatch& mb,
                        const PpoLossOptions& options, std::vector<T>* grad) {
  const double inv_n = 1.0 / mb.size;
  nn::PolicyNetCache<T> cache;
  std::vector<T> obs(mb.observations.begin(), mb.observations.end());
  net.Forward(params, obs.data(), mb.size, &cache);
  nn::Matrix<T> d_mean(kActionDim, mb.size), d_value(1, mb.size);
  std::vector<T> d_log_std(kActionDim, T(0));
  PpoLossSums sums;
  PpoSampleLoss(options, inv_n, mb, 0, mb.size, cache.outputs, &d_mean, &d_value,
                d_log_std.data(), &sums);
  const T* log_std = params + net.log_std_offset();
  const double entropy = static_cast<double>(nn::GaussianEntropy(log_std, kActionDim));
  const double loss = sums.policy_loss * inv_n + options.vf_coef * sums.value_loss * inv_n -
                      options.ent_coef * entropy;
  if (grad != nullptr) {
    net.Backward(params, d_mean, d_value, &cache, grad->data());
    for (int d = 0; d < kActionDim; ++d) {
      (*grad)[net.log_std_offset() + d] += d_log_std[d] - static_cast<T>(options.ent_coef);
    }
  }
  return loss;
}

void NormalizeAdvantages(std::vector<float>* advantages) {
  const size_t n = advantages->size();
  if (n < 2) return;
  double mean = 0;
  for (float a : *advantages) mean += a;
  mean /= static_cast<double>(n);
  double ss = 0;
  for (float a : *advantages) ss += (a - mean) * (a - mean);
  const double std = std::sqrt(ss / static_cast<double>(n - 1));
  for (float& a : *advantages) a = static_cast<float>((a - mean) / (std + kAdvantageStdEps));
}

double ExplainedVariance(const std::vector<float>& values, const std::vector<float>& returns) {
  const size_t n = returns.size();
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  double mean_r = 0, mean_d = 0;
  for (size_t k = 0; k < n; ++k) {
    mean_r += returns[k];
    mean_d += returns[k] - values[k];
  }
  mean_r /= static_cast<double>(n);
  mean_d /= static_cast<double>(n);
  double var_r = 0, var_d = 0;
  for (size_t k = 0; k < n; ++k) {
    var_r += (returns[k] - mean_r) * (returns[k] - mean_r);
    const double d = returns[k] - values[k] - mean_d;
    var_d += d * d;
  }
  if (var_r == 0) return std::numeric_limits<double>::quiet_NaN();
  return 1.0 - var_d / var_r;
}

void RandomPermutation(int64_t n, Rng* rng, std::vector<int64_t>* permutation) {
  permutation->resize(static_cast<size_t>(n));
  for (int64_t k = 0; k < n; ++k) (*permutation)[k] = k;
  for (int64_t k = n - 1; k > 0; --k) std::swap((*permutation)[k], (*permutation)[rng->Integer(k + 1)]);
}

PpoUpdater::PpoUpdater(const nn::PolicyNet<float>* net, const PpoOptions& options)
    : net_(net), options_(options), gradient_(net, options.num_threads),
      part_sums_(static_cast<size_t>(options.num_threads)) {}

void PpoUpdater::Gather(const RolloutBatch& batch, const int64_t* indices, int n) {
  mb_.size = n;
  mb_.observations.resize(static_cast<size_t>(n) * kObsSize);
  mb_.actions.resize(static_cast<size_t>(n) * kActionDim);
  mb_.old_log_probs.resize(n);
  mb_.old_values.resize(n);
  mb_.advantages.resize(n);
  mb_.returns.resize(n);
  for (int i = 0; i < n; ++i) {
    const int64_t k = indices[i];
    std::copy_n(batch.observations.data() + k * kObsSize, kObsSize,
                mb_.observations.data() + static_cast<int64_t>(i) * kObsSize);
    mb_.actions[2 * i] = batch.actions[2 * k];
    mb_.actions[2 * i + 1] = batch.actions[2 * k + 1];
    mb_.old_log_probs[i] = batch.log_probs[k];
    mb_.old_values[i] = batch.values[k];
    mb_.advantages[i] = advantages_[k];
    mb_.returns[i] = returns_[k];
  }
  if (options_.normalize_advantage) NormalizeAdvantages(&mb_.advantages);
}

PpoStats PpoUpdater::Update(const RolloutBatch& batch, double learning_rate,
                            std::vector<float>* params, nn::Adam* adam, Rng* rng) {
  AVDRL_CHECK(static_cast<int64_t>(params->size()) == net_->num_params());
  PpoStats stats;
  stats.learning_rate = learning_rate;
  ComputeGae(batch, options_.gamma, options_.gae_lambda, &advantages_, &returns_);
  stats.explained_variance = ExplainedVariance(batch.values, returns_);
  for (size_t k = 0; k < advantages_.size(); ++k) {
    stats.advantage_mean += advantages_[k];
    stats.return_mean += returns_[k];
  }
  stats.advantage_mean /= static_cast<double>(advantages_.size());
  stats.return_mean /= static_cast<double>(returns_.size());

  const int64_t total = batch.size();
  const int64_t log_std_offset = net_->log_std_offset();
  double entropy_sum = 0;
  PpoLossSums all;
  double grad_norm_sum = 0;
  bool first = true;
  for (int epoch = 0; epoch < options_.num_epochs && !stats.early_stopped; ++epoch) {
    ++stats.epochs;
    RandomPermutation(total, rng, &permutation_);
    for (int64_t start = 0; start < total; start += options_.minibatch_size) {
      const int n = static_cast<int>(std::min<int64_t>(options_.minibatch_size, total - start));
      Gather(batch, permutation_.data() + start, n);
      const double inv_n = 1.0 / n;
      for (PpoLossSums& s : part_sums_) s = PpoLossSums();
      gradient_.Compute(
          params->data(), mb_.observations.data(), n,
          [&](int part, int begin, int end, const nn::PolicyOutputs<float>& out,
              nn::Matrix<float>* d_mean, nn::Matrix<float>* d_value, float* grad) {
            PpoSampleLoss(options_.loss, inv_n, mb_, begin, end, out, d_mean, d_value,
                          grad + log_std_offset, &part_sums_[part]);
          },
          &grad_);
      PpoLossSums mb_sums;
      for (const PpoLossSums& s : part_sums_) mb_sums.Add(s);
      const float* log_std = params->data() + log_std_offset;
      const double entropy = nn::GaussianEntropy(log_std, kActionDim);
      // The entropy bonus: d(-ent_coef * entropy)/d log_std_d = -ent_coef.
      for (int d = 0; d < kActionDim; ++d) {
        grad_[log_std_offset + d] -= static_cast<float>(options_.loss.ent_coef);
      }
      if (first) {
        stats.first_minibatch_max_abs_ratio_deviation = mb_sums.max_abs_ratio_deviation;
        first = false;
      }
      ++stats.minibatches;
      all.policy_loss += mb_sums.policy_loss * inv_n;
      all.value_loss += mb_sums.value_loss * inv_n;
      all.approx_kl += mb_sums.approx_kl * inv_n;
      all.clipped += mb_sums.clipped * inv_n;
      entropy_sum += entropy;
      if (options_.target_kl > 0 && mb_sums.approx_kl * inv_n > 1.5 * options_.target_kl) {
        stats.early_stopped = true;
        break;
      }
      // A minibatch whose loss or gradient is not finite (a poisoned batch) is not stepped on:
      // it would turn every parameter it reaches into NaN.
      const double norm = ClipGradientNorm(options_.max_grad_norm, &grad_);
      if (!std::isfinite(norm) || !std::isfinite(mb_sums.policy_loss) || !std::isfinite(mb_sums.value_loss)) {
        ++stats.skipped_steps;
        continue;
      }
      grad_norm_sum += norm;
      adam->Step(grad_.data(), learning_rate, params->data());
    }
  }
  const double m = std::max(stats.minibatches, 1);
  stats.policy_loss = all.policy_loss / m;
  stats.value_loss = all.value_loss / m;
  stats.approx_kl = all.approx_kl / m;
  stats.clip_fraction = all.clipped / m;
  stats.entropy = entropy_sum / m;
  const int steps_taken = stats.minibatches - (stats.early_stopped ? 1 : 0) - stats.skipped_steps;
  stats.grad_norm = steps_taken > 0 ? grad_norm_sum / steps_taken : 0.0;
  return stats;
}

template void PpoSampleLoss<float>(const PpoLossOptions&, double, const PpoMinibatch&, int, int,
                                   const nn::PolicyOutputs<float>&, nn::Matrix<float>*,
                                   nn::Matrix<float>*, float*, PpoLossSums*);
template void PpoSampleLoss<double>(const PpoLossOptions&, double, const PpoMinibatch&, int, int,
                                    const nn::PolicyOutputs<double>&, nn::Matrix<double>*,
                                    nn::Matrix<double>*, double*, PpoLossSums*);
template double PpoMinibatchLoss<float>(const nn::PolicyNet<float>&, const float*,
                                        const PpoMinibatch&, const PpoLossOptions&,
                                        std::vector<float>*);
template double PpoMinibatchLoss<double>(const nn::PolicyNet<double>&, const double*,
                                         const PpoMinibatch&, const PpoLossOptions&,
                                         std::vector<double>*);

}  // namespace avdrl::rl
