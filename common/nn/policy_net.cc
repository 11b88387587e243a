#include "common/nn/policy_net.h"

#include <algorithm>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/nn/check.h"
#include "common/nn/model_spec.h"

namespace avdrl::nn {
namespace {

// Infer works through the batch in chunks of this many samples, so that its scratch stays small
// (7 x 64 embeddings of 64 floats: 112 KiB) and in cache.
constexpr int kInferChunk = 64;

template <typename T>
Mlp<T> MakeHead(const proto::ModelSpec& spec, const std::string& name) {
  std::vector<Dense<T>> layers;
  for (int l = 0; l < spec.head_hidden_layers(); ++l) {
    layers.push_back(MakeDense<T>(spec, absl::StrCat(name, ".", l), true, Activation::kTanh));
  }
  layers.push_back(MakeDense<T>(spec, name + ".out", true, Activation::kNone));
  return Mlp<T>(std::move(layers));
}

}  // namespace

template <typename T>
absl::StatusOr<PolicyNet<T>> PolicyNet<T>::Create(const proto::ModelSpec& spec) {
  if (absl::Status s = ValidateModelSpec(spec); !s.ok()) return s;
  return PolicyNet<T>(spec, MakeExtractor<T>(spec), MakeHead<T>(spec, "policy"),
                      MakeHead<T>(spec, "value"), TensorOffset(spec, "log_std"));
}

template <typename T>
PolicyNet<T>::PolicyNet(proto::ModelSpec spec, std::shared_ptr<const Extractor<T>> extractor,
                        Mlp<T> policy, Mlp<T> value, int64_t log_std_offset)
    : spec_(std::move(spec)),
      extractor_(std::move(extractor)),
      policy_(std::move(policy)),
      value_(std::move(value)),
      log_std_offset_(log_std_offset) {}

template <typename T>
void PolicyNet<T>::Infer(const T* params, const T* obs, int batch, InferenceWorkspace<T>* ws,
                         PolicyOutputs<T>* out) const {
  AVDRL_CHECK(batch >= 0);
  out->mean.resize(action_dim(), batch);
  out->value.resize(1, batch);
  out->log_std = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>>(params + log_std_offset_,
                                                                      action_dim());
  out->attention.resize(attention_heads() * kObservationRows, batch);
  for (int offset = 0; offset < batch; offset += kInferChunk) {
    InferChunk(params, obs, offset, std::min(kInferChunk, batch - offset), ws, out);
  }
}

template <typename T>
void PolicyNet<T>::InferHead(const T* params, const Mlp<T>& head, const Matrix<T>& features,
                             InferenceWorkspace<T>* ws, Eigen::Ref<Matrix<T>> out) const {
  const Eigen::Index n = features.cols();
  const Matrix<T>* in = &features;
  Matrix<T>* buffers[2] = {&ws->ping, &ws->pong};
  const size_t last = head.layers().size() - 1;
  for (size_t l = 0; l < last; ++l) {
    Matrix<T>* next = buffers[l % 2];
    next->resize(head.layers()[l].out(), n);
    head.layers()[l].Forward(params, *in, *next);
    in = next;
  }
  head.layers()[last].Forward(params, *in, out);
}

template <typename T>
void PolicyNet<T>::InferChunk(const T* params, const T* obs, int offset, int n,
                              InferenceWorkspace<T>* ws, PolicyOutputs<T>* out) const {
  const T* chunk = obs + static_cast<int64_t>(offset) * kObservationSize;
  extractor_->Infer(params, chunk, n, &ws->extractor, &ws->features,
                    out->attention.middleCols(offset, n));
  InferHead(params, policy_, ws->features, ws, out->mean.middleCols(offset, n));
  InferHead(params, value_, ws->features, ws, out->value.middleCols(offset, n));
}

template <typename T>
void PolicyNet<T>::Forward(const T* params, const T* obs, int batch,
                           PolicyNetCache<T>* cache) const {
  AVDRL_CHECK(batch >= 0);
  PolicyNetCache<T>& c = *cache;
  const Matrix<T>& features =
      extractor_->Forward(params, obs, batch, &c.extractor, &c.outputs.attention);
  policy_.Forward(params, features, &c.policy);
  value_.Forward(params, features, &c.value);
  c.outputs.mean = c.policy.outputs.back();
  c.outputs.value = c.value.outputs.back();
  c.outputs.log_std = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>>(
      params + log_std_offset_, action_dim());
}

template <typename T>
void PolicyNet<T>::Backward(const T* params, const Eigen::Ref<const Matrix<T>>& d_mean,
                            const Eigen::Ref<const Matrix<T>>& d_value, PolicyNetCache<T>* cache,
                            T* grad) const {
  PolicyNetCache<T>& c = *cache;
  const Eigen::Index batch = c.outputs.mean.cols();
  AVDRL_CHECK(d_mean.rows() == action_dim() && d_mean.cols() == batch);
  AVDRL_CHECK(d_value.rows() == 1 && d_value.cols() == batch);
  const Matrix<T>& features = extractor_->Features(&c.extractor);
  policy_.Backward(params, features, d_mean, &c.policy, grad, &c.d_features);
  value_.Backward(params, features, d_value, &c.value, grad, &c.d_features_value);
  c.d_features += c.d_features_value;
  extractor_->Backward(params, c.d_features, &c.extractor, grad);
}

template struct PolicyNetCache<float>;
template struct PolicyNetCache<double>;
template class PolicyNet<float>;
template class PolicyNet<double>;

}  // namespace avdrl::nn
