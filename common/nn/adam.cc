#include "common/nn/adam.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/nn/eigen.h"
#include "absl/strings/str_cat.h"

namespace avdrl::nn {

Adam::Adam(int64_t num_params, const AdamOptions& options)
    : options_(options), m_(static_cast<size_t>(num_params), 0.0f),
      v_(static_cast<size_t>(num_params), 0.0f) {}

void Adam::Step(const float* grad, double lr, float* params) {
  ++step_;
  const double t = static_cast<double>(step_);
  const float b1 = static_cast<float>(options_.beta1);
  const float b2 = static_cast<float>(options_.beta2);
  const float step_size = static_cast<float>(lr / (1.0 - std::pow(options_.beta1, t)));
  const float bias_correction2_sqrt = static_cast<float>(std::sqrt(1.0 - std::pow(options_.beta2, t)));
  const float eps = static_cast<float>(options_.eps);
  const Eigen::Index n = static_cast<Eigen::Index>(m_.size());
  Eigen::Map<const Eigen::ArrayXf> g(grad, n);
  Eigen::Map<Eigen::ArrayXf> m(m_.data(), n);
  Eigen::Map<Eigen::ArrayXf> v(v_.data(), n);
  Eigen::Map<Eigen::ArrayXf> p(params, n);
  m = b1 * m + (1.0f - b1) * g;
  v = b2 * v + (1.0f - b2) * g * g;
  p -= step_size * m / (v.sqrt() / bias_correction2_sqrt + eps);
}

absl::Status Adam::Restore(std::vector<float> m, std::vector<float> v, int64_t step) {
  if (m.size() != m_.size() || v.size() != v_.size()) {
    return absl::InvalidArgumentError(absl::StrCat("Adam state has ", m.size(), " and ", v.size(),
                                                   " moments, the model has ", m_.size(),
                                                   " parameters"));
  }
  if (step < 0) return absl::InvalidArgumentError(absl::StrCat("Adam step ", step, " < 0"));
  m_ = std::move(m);
  v_ = std::move(v);
  step_ = step;
  return absl::OkStatus();
}

void Adam::Reset() {
  std::fill(m_.begin(), m_.end(), 0.0f);
  std::fill(v_.begin(), v_.end(), 0.0f);
  step_ = 0;
}

}  // namespace avdrl::nn
