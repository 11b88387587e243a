#include "common/rl/minibatch_gradient.h"

#include <algorithm>
#include <cmath>

#include "common/nn/check.h"
#include "common/nn/model_spec.h"

namespace avdrl::rl {
namespace {

// torch.nn.utils.clip_grad_norm_'s guard against a zero norm.
constexpr double kClipEps = 1e-6;

}  // namespace

MinibatchGradient::MinibatchGradient(const nn::PolicyNet<float>* net, int num_threads)
    : net_(net), runner_(num_threads), parts_(static_cast<size_t>(num_threads)) {
  for (Part& p : parts_) p.grad.assign(static_cast<size_t>(net->num_params()), 0.0f);
}

void MinibatchGradient::PartRange(int n, int part, int num_parts, int* begin, int* end) {
  *begin = static_cast<int>(int64_t{n} * part / num_parts);
  *end = static_cast<int>(int64_t{n} * (part + 1) / num_parts);
}

void MinibatchGradient::Compute(const float* params, const float* observations, int n,
                                const ChunkLoss& loss, std::vector<float>* grad) {
  const int num_parts = runner_.num_parts();
  runner_.Run([&](int part) {
    Part& p = parts_[part];
    std::fill(p.grad.begin(), p.grad.end(), 0.0f);
    int begin, end;
    PartRange(n, part, num_parts, &begin, &end);
    for (int lo = begin; lo < end; lo += kGradientChunk) {
      const int hi = std::min(end, lo + kGradientChunk);
      net_->Forward(params, observations + static_cast<int64_t>(lo) * nn::kObservationSize,
                    hi - lo, &p.cache);
      p.d_mean.resize(net_->action_dim(), hi - lo);
      p.d_value.resize(1, hi - lo);
      loss(part, lo, hi, p.cache.outputs, &p.d_mean, &p.d_value, p.grad.data());
      net_->Backward(params, p.d_mean, p.d_value, &p.cache, p.grad.data());
    }
  });
  *grad = parts_[0].grad;
  for (int part = 1; part < num_parts; ++part) {
    Eigen::Map<Eigen::ArrayXf>(grad->data(), static_cast<Eigen::Index>(grad->size())) +=
        Eigen::Map<const Eigen::ArrayXf>(parts_[part].grad.data(),
                                          static_cast<Eigen::Index>(grad->size()));
  }
}

double ClipGradientNorm(double max_norm, std::vector<float>* grad) {
  // kLanes independent double accumulators (element k goes to lane k % kLanes), added in lane
  // order at the end: a fixed summation order that the compiler can still vectorise.
  constexpr int kLanes = 16;
  double lanes[kLanes] = {};
  const float* g = grad->data();
  const size_t n = grad->size();
  size_t k = 0;
  for (; k + kLanes <= n; k += kLanes) {
    for (int j = 0; j < kLanes; ++j) lanes[j] += static_cast<double>(g[k + j]) * g[k + j];
  }
  for (int j = 0; k < n; ++k, ++j) lanes[j] += static_cast<double>(g[k]) * g[k];
  double sum = 0;
  for (double lane : lanes) sum += lane;
  const double norm = std::sqrt(sum);
  if (max_norm > 0) {
    const double coef = max_norm / (norm + kClipEps);
    if (coef < 1.0) {
      const float c = static_cast<float>(coef);
      for (float& g : *grad) g *= c;
    }
  }
  return norm;
}

}  // namespace avdrl::rl
