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

int64_t Offset(const proto::ModelSpec& spec, const std::string& name) {
  const proto::TensorInfo* t = FindTensor(spec, name);
  AVDRL_CHECK(t != nullptr);  // ValidateModelSpec passed, so every tensor exists
  return t->offset();
}

template <typename T>
Dense<T> MakeDense(const proto::ModelSpec& spec, const std::string& name, bool bias,
                   Activation act) {
  const proto::TensorInfo* w = FindTensor(spec, name + ".weight");
  AVDRL_CHECK(w != nullptr && w->shape_size() == 2);
  return Dense<T>(static_cast<int>(w->shape(0)), static_cast<int>(w->shape(1)), act, w->offset(),
                  bias ? Offset(spec, name + ".bias") : -1);
}

template <typename T>
Mlp<T> MakeHead(const proto::ModelSpec& spec, const std::string& name) {
  std::vector<Dense<T>> layers;
  for (int l = 0; l < spec.head_hidden_layers(); ++l) {
    layers.push_back(MakeDense<T>(spec, absl::StrCat(name, ".", l), true, Activation::kTanh));
  }
  layers.push_back(MakeDense<T>(spec, name + ".out", true, Activation::kNone));
  return Mlp<T>(std::move(layers));
}

template <typename T>
Mlp<T> MakeEmbedding(const proto::ModelSpec& spec, const std::string& name) {
  std::vector<Dense<T>> layers;
  layers.push_back(MakeDense<T>(spec, name + ".0", true, Activation::kRelu));
  layers.push_back(MakeDense<T>(spec, name + ".1", true, Activation::kRelu));
  return Mlp<T>(std::move(layers));
}

// rl-agents: mask = presence < 0.5, so a row is present unless its presence is below the threshold.
template <typename T>
void ComputePresence(const T* obs, int batch, std::vector<uint8_t>* present) {
  present->resize(static_cast<size_t>(kObservationRows) * batch);
  for (int b = 0; b < batch; ++b) {
    for (int j = 0; j < kObservationRows; ++j) {
      const T presence = obs[b * kObservationSize + j * kObservationColumns + kPresenceColumn];
      (*present)[j + kObservationRows * b] = !(presence < static_cast<T>(kPresenceThreshold));
    }
  }
}

template <typename T>
using ObsMap = Eigen::Map<const Matrix<T>, 0, Eigen::OuterStride<>>;

}  // namespace

template <typename T>
const Matrix<T>& PolicyNetCache<T>::features() const {
  return is_attention ? attention.features : extractor.outputs.back();
}

template <typename T>
absl::StatusOr<PolicyNet<T>> PolicyNet<T>::Create(const proto::ModelSpec& spec) {
  if (absl::Status s = ValidateModelSpec(spec); !s.ok()) return s;
  std::optional<Mlp<T>> extractor, ego, others;
  std::optional<EgoAttention<T>> attention;
  if (spec.architecture() == proto::ARCH_MLP) {
    std::vector<Dense<T>> layers;
    layers.push_back(MakeDense<T>(spec, "extractor.0", true, Activation::kRelu));
    layers.push_back(MakeDense<T>(spec, "extractor.1", true, Activation::kRelu));
    extractor.emplace(std::move(layers));
  } else {
    ego.emplace(MakeEmbedding<T>(spec, "ego_embedding"));
    others.emplace(MakeEmbedding<T>(spec, "others_embedding"));
    attention.emplace(spec.feature_size(), spec.attention_heads(), kObservationRows,
                      Offset(spec, "attention.query.weight"), Offset(spec, "attention.key.weight"),
                      Offset(spec, "attention.value.weight"),
                      Offset(spec, "attention.combine.weight"));
  }
  return PolicyNet<T>(spec, std::move(extractor), std::move(ego), std::move(others),
                      std::move(attention), MakeHead<T>(spec, "policy"),
                      MakeHead<T>(spec, "value"), Offset(spec, "log_std"));
}

template <typename T>
PolicyNet<T>::PolicyNet(proto::ModelSpec spec, std::optional<Mlp<T>> extractor,
                        std::optional<Mlp<T>> ego, std::optional<Mlp<T>> others,
                        std::optional<EgoAttention<T>> attention, Mlp<T> policy, Mlp<T> value,
                        int64_t log_std_offset)
    : spec_(std::move(spec)),
      extractor_(std::move(extractor)),
      ego_(std::move(ego)),
      others_(std::move(others)),
      attention_(std::move(attention)),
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
  if (extractor_.has_value()) {
    const std::vector<Dense<T>>& layers = extractor_->layers();
    ws->hidden.resize(layers[0].out(), n);
    layers[0].Forward(params, ObsMap<T>(chunk, kObservationSize, n, Eigen::OuterStride<>(kObservationSize)),
                      ws->hidden);
    ws->features.resize(layers[1].out(), n);
    layers[1].Forward(params, ws->hidden, ws->features);
  } else {
    const int rows = kObservationRows;
    const std::vector<Dense<T>>& ego = ego_->layers();
    const std::vector<Dense<T>>& others = others_->layers();
    // Embeddings of every row, slot-major: column j * n + b is row j of sample b.
    ws->hidden.resize(ego[0].out(), rows * n);
    for (int j = 0; j < rows; ++j) {
      const Dense<T>& layer = j == 0 ? ego[0] : others[0];
      layer.Forward(params,
                    ObsMap<T>(chunk + j * kObservationColumns, kObservationColumns, n,
                              Eigen::OuterStride<>(kObservationSize)),
                    ws->hidden.middleCols(j * n, n));
    }
    ws->embedded.resize(ego[1].out(), rows * n);
    ego[1].Forward(params, ws->hidden.leftCols(n), ws->embedded.leftCols(n));
    others[1].Forward(params, ws->hidden.rightCols((rows - 1) * n),
                      ws->embedded.rightCols((rows - 1) * n));
    const EgoAttention<T>& att = *attention_;
    const int d = att.feature_size();
    ws->keys.resize(d, rows * n);
    ws->values.resize(d, rows * n);
    ws->query.resize(d, n);
    att.key().Forward(params, ws->embedded, ws->keys);
    att.value().Forward(params, ws->embedded, ws->values);
    att.query().Forward(params, ws->embedded.leftCols(n), ws->query);
    ComputePresence(chunk, n, &ws->present);
    ws->heads.resize(d, n);
    const T* keys[kMaxAttentionRows];
    const T* values[kMaxAttentionRows];
    for (int b = 0; b < n; ++b) {
      for (int j = 0; j < rows; ++j) {
        keys[j] = ws->keys.col(j * n + b).data();
        values[j] = ws->values.col(j * n + b).data();
      }
      AttendOneSample(d, att.heads(), rows, ws->query.col(b).data(), keys, values,
                      ws->present.data() + rows * b, out->attention.col(offset + b).data(),
                      ws->heads.col(b).data());
    }
    ws->combined.resize(d, n);
    att.combine().Forward(params, ws->heads, ws->combined);
    ws->features.resize(d, n);
    ws->features = (ws->combined + ws->embedded.leftCols(n)) * T(0.5);
  }
  InferHead(params, policy_, ws->features, ws, out->mean.middleCols(offset, n));
  InferHead(params, value_, ws->features, ws, out->value.middleCols(offset, n));
}

template <typename T>
void PolicyNet<T>::Forward(const T* params, const T* obs, int batch,
                           PolicyNetCache<T>* cache) const {
  AVDRL_CHECK(batch >= 0);
  PolicyNetCache<T>& c = *cache;
  c.is_attention = is_attention();
  if (extractor_.has_value()) {
    c.x0 = ObsMap<T>(obs, kObservationSize, batch, Eigen::OuterStride<>(kObservationSize));
    extractor_->Forward(params, c.x0, &c.extractor);
  } else {
    const int rows = kObservationRows;
    c.x0.resize(kObservationColumns, rows * batch);
    for (int b = 0; b < batch; ++b) {
      for (int j = 0; j < rows; ++j) {
        c.x0.col(j * batch + b) = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>>(
            obs + static_cast<int64_t>(b) * kObservationSize + j * kObservationColumns,
            kObservationColumns);
      }
    }
    ComputePresence(obs, batch, &c.present);
    ego_->Forward(params, c.x0.leftCols(batch), &c.ego);
    others_->Forward(params, c.x0.rightCols((rows - 1) * batch), &c.others);
    attention_->Forward(params, c.ego.outputs.back(), c.others.outputs.back(), c.present.data(),
                        &c.attention);
  }
  const Matrix<T>& features = c.features();
  policy_.Forward(params, features, &c.policy);
  value_.Forward(params, features, &c.value);
  c.outputs.mean = c.policy.outputs.back();
  c.outputs.value = c.value.outputs.back();
  c.outputs.log_std = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>>(
      params + log_std_offset_, action_dim());
  if (is_attention()) {
    c.outputs.attention = c.attention.p;
  } else {
    c.outputs.attention.resize(0, batch);
  }
}

template <typename T>
void PolicyNet<T>::Backward(const T* params, const Eigen::Ref<const Matrix<T>>& d_mean,
                            const Eigen::Ref<const Matrix<T>>& d_value, PolicyNetCache<T>* cache,
                            T* grad) const {
  PolicyNetCache<T>& c = *cache;
  const Eigen::Index batch = c.outputs.mean.cols();
  AVDRL_CHECK(d_mean.rows() == action_dim() && d_mean.cols() == batch);
  AVDRL_CHECK(d_value.rows() == 1 && d_value.cols() == batch);
  const Matrix<T>& features = c.features();
  policy_.Backward(params, features, d_mean, &c.policy, grad, &c.d_features);
  value_.Backward(params, features, d_value, &c.value, grad, &c.d_features_value);
  c.d_features += c.d_features_value;
  if (extractor_.has_value()) {
    extractor_->Backward(params, c.x0, c.d_features, &c.extractor, grad, nullptr);
  } else {
    const int rows = kObservationRows;
    attention_->Backward(params, c.ego.outputs.back(), c.others.outputs.back(), c.present.data(),
                         c.d_features, &c.attention, grad, &c.d_e0, &c.d_eo);
    ego_->Backward(params, c.x0.leftCols(batch), c.d_e0, &c.ego, grad, nullptr);
    others_->Backward(params, c.x0.rightCols((rows - 1) * batch), c.d_eo, &c.others, grad,
                      nullptr);
  }
}

template struct PolicyNetCache<float>;
template struct PolicyNetCache<double>;
template class PolicyNet<float>;
template class PolicyNet<double>;

}  // namespace avdrl::nn
