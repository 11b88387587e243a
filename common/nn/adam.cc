#include "common/nn/adam.h"

#include <algorithm>
#include <cmath>
#include <utility>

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
  // A plain loop of correctly rounded IEEE operations (std::sqrt, not Eigen's fast approximate
  // psqrt, whose results differ from the scalar path's, so that Eigen's alignment peeling would
  // make the update depend on where the vectors were allocated). adam.cc is compiled with
  // -fno-math-errno so that the loop still vectorises (vsqrtps is exact too).
  const size_t n = m_.size();
  float* m = m_.data();
  float* v = v_.data();
  for (size_t k = 0; k < n; ++k) {
    const float g = grad[k];
    m[k] = b1 * m[k] + (1.0f - b1) * g;
    v[k] = b2 * v[k] + (1.0f - b2) * g * g;
    params[k] -= step_size * m[k] / (std::sqrt(v[k]) / bias_correction2_sqrt + eps);
  }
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
