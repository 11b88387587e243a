#include "common/nn/architecture.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/nn/check.h"
#include "common/nn/ego_attention.h"
#include "common/nn/layers.h"
#include "common/nn/model_spec.h"

namespace avdrl::nn {

const double kHiddenGain = std::sqrt(2.0);

void TableBuilder::AddDense(const std::string& name, int in, int out, bool bias, double gain) {
  Add(name + ".weight", {in, out}, proto::ROLE_WEIGHT, gain);
  if (bias) Add(name + ".bias", {out}, proto::ROLE_BIAS, 0.0);
}

void TableBuilder::AddMlpHead(const std::string& name, int in, int hidden_layers, int hidden,
                              int out, double out_gain) {
  int width = in;
  for (int l = 0; l < hidden_layers; ++l) {
    AddDense(absl::StrCat(name, ".", l), width, hidden, true, kHiddenGain);
    width = hidden;
  }
  AddDense(name + ".out", width, out, true, out_gain);
}

void TableBuilder::Add(const std::string& name, const std::vector<int64_t>& shape,
                       proto::TensorRole role, double gain) {
  proto::TensorInfo* t = spec_->add_tensors();
  t->set_name(name);
  int64_t size = 1;
  for (int64_t s : shape) {
    t->add_shape(s);
    size *= s;
  }
  t->set_offset(offset_);
  t->set_role(role);
  if (role == proto::ROLE_WEIGHT) t->set_init_gain(gain);
  offset_ += size;
}

absl::Status CheckFieldRange(const std::string& prefix, const char* field, int64_t value,
                             int64_t lo, int64_t hi) {
  if (value < lo || value > hi) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, ".", field, " must be in [", lo, ", ",
                                                   hi, "], got ", value));
  }
  return absl::OkStatus();
}

int64_t TensorOffset(const proto::ModelSpec& spec, const std::string& name) {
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
                  bias ? TensorOffset(spec, name + ".bias") : -1);
}

template Dense<float> MakeDense<float>(const proto::ModelSpec&, const std::string&, bool,
                                       Activation);
template Dense<double> MakeDense<double>(const proto::ModelSpec&, const std::string&, bool,
                                         Activation);

namespace {

constexpr int kMaxMlpHidden = 16384;

// Two ReLU layers, "<name>.0" and "<name>.1".
template <typename T>
Mlp<T> MakeReluPair(const proto::ModelSpec& spec, const std::string& name) {
  std::vector<Dense<T>> layers;
  layers.push_back(MakeDense<T>(spec, name + ".0", true, Activation::kRelu));
  layers.push_back(MakeDense<T>(spec, name + ".1", true, Activation::kRelu));
  return Mlp<T>(std::move(layers));
}

template <typename T>
using ObsMap = Eigen::Map<const Matrix<T>, 0, Eigen::OuterStride<>>;

// ---- The MLP baseline (docs/model.md section 4.1) ------------------------------------------------
// The 35 observation numbers through two ReLU layers: 35 -> mlp_hidden_size -> D.

template <typename T>
class MlpExtractor final : public Extractor<T> {
 public:
  explicit MlpExtractor(const proto::ModelSpec& spec) : mlp_(MakeReluPair<T>(spec, "extractor")) {}

  void Infer(const T* params, const T* obs, int n, ExtractorSlot* scratch, Matrix<T>* features,
             Eigen::Ref<Matrix<T>> /*attention*/) const override {
    Scratch& s = *scratch->Get<Scratch>();
    const std::vector<Dense<T>>& layers = mlp_.layers();
    s.hidden.resize(layers[0].out(), n);
    layers[0].Forward(params, ObsMap<T>(obs, kObservationSize, n, Eigen::OuterStride<>(kObservationSize)),
                      s.hidden);
    features->resize(layers[1].out(), n);
    layers[1].Forward(params, s.hidden, *features);
  }

  const Matrix<T>& Forward(const T* params, const T* obs, int batch, ExtractorSlot* cache,
                           Matrix<T>* attention) const override {
    Cache& c = *cache->Get<Cache>();
    c.x0 = ObsMap<T>(obs, kObservationSize, batch, Eigen::OuterStride<>(kObservationSize));
    mlp_.Forward(params, c.x0, &c.mlp);
    attention->resize(0, batch);
    return c.mlp.outputs.back();
  }

  const Matrix<T>& Features(ExtractorSlot* cache) const override {
    return cache->Get<Cache>()->mlp.outputs.back();
  }

  void Backward(const T* params, const Matrix<T>& d_features, ExtractorSlot* cache,
                T* grad) const override {
    Cache& c = *cache->Get<Cache>();
    mlp_.Backward(params, c.x0, d_features, &c.mlp, grad, nullptr);
  }

 private:
  struct Scratch : ExtractorState {
    Matrix<T> hidden;
  };
  struct Cache : ExtractorState {
    Matrix<T> x0;  // (35 x B) observations
    MlpCache<T> mlp;
  };

  Mlp<T> mlp_;
};

const Architecture kMlp = {
    proto::ARCH_MLP,
    "ARCH_MLP",
    /*configure=*/
    [](const proto::ModelConfig& config, const std::string& p, proto::ModelSpec* spec) {
      if (absl::Status s = CheckFieldRange(p, "mlp_hidden_size", config.mlp_hidden_size(), 1,
                                      kMaxMlpHidden);
          !s.ok()) {
        return s;
      }
      spec->set_mlp_hidden_size(config.mlp_hidden_size());
      return absl::OkStatus();
    },
    /*to_config=*/
    [](const proto::ModelSpec& spec, proto::ModelConfig* config) {
      config->set_mlp_hidden_size(spec.mlp_hidden_size());
    },
    /*add_tensors=*/
    [](const proto::ModelSpec& spec, TableBuilder* table) {
      table->AddDense("extractor.0", kObservationSize, spec.mlp_hidden_size(), true, kHiddenGain);
      table->AddDense("extractor.1", spec.mlp_hidden_size(), spec.feature_size(), true,
                      kHiddenGain);
    },
    /*forward_macs=*/
    [](const proto::ModelSpec& spec) -> int64_t {
      return int64_t{kObservationSize} * spec.mlp_hidden_size() +
             int64_t{spec.mlp_hidden_size()} * spec.feature_size();
    },
    /*backward_flops=*/
    [](const proto::ModelSpec& spec) -> int64_t {
      const int64_t first = int64_t{kObservationSize} * spec.mlp_hidden_size();
      const int64_t second = int64_t{spec.mlp_hidden_size()} * spec.feature_size();
      return 2 * (first + 2 * second);
    },
    /*describe=*/[](const proto::ModelSpec&) -> std::string { return "MLP baseline"; },
    /*describe_sizes=*/
    [](const proto::ModelSpec& spec) { return absl::StrCat("MLP hidden ", spec.mlp_hidden_size()); },
    /*observation_layers=*/
    [](const proto::ModelSpec&) { return std::vector<ObservationLayer>{{"extractor.0", 0, true}}; },
    [](const proto::ModelSpec& spec) -> std::unique_ptr<Extractor<float>> {
      return std::make_unique<MlpExtractor<float>>(spec);
    },
    [](const proto::ModelSpec& spec) -> std::unique_ptr<Extractor<double>> {
      return std::make_unique<MlpExtractor<double>>(spec);
    },
};

// ---- Ego-attention (docs/model.md section 4.2) --------------------------------------------------
// Each row embedded (the ego's and the others' own ReLU pairs, 5 -> embedding_hidden_size -> D),
// then common/nn/ego_attention.h's multi-head attention of the ego row over every row.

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
class EgoAttentionExtractor final : public Extractor<T> {
 public:
  explicit EgoAttentionExtractor(const proto::ModelSpec& spec)
      : ego_(MakeReluPair<T>(spec, "ego_embedding")),
        others_(MakeReluPair<T>(spec, "others_embedding")),
        attention_(spec.feature_size(), spec.attention_heads(), kObservationRows,
                   TensorOffset(spec, "attention.query.weight"), TensorOffset(spec, "attention.key.weight"),
                   TensorOffset(spec, "attention.value.weight"),
                   TensorOffset(spec, "attention.combine.weight")) {}

  void Infer(const T* params, const T* chunk, int n, ExtractorSlot* scratch, Matrix<T>* features,
             Eigen::Ref<Matrix<T>> attention) const override {
    Scratch& s = *scratch->Get<Scratch>();
    const int rows = kObservationRows;
    const std::vector<Dense<T>>& ego = ego_.layers();
    const std::vector<Dense<T>>& others = others_.layers();
    // Embeddings of every row, slot-major: column j * n + b is row j of sample b.
    s.hidden.resize(ego[0].out(), rows * n);
    for (int j = 0; j < rows; ++j) {
      const Dense<T>& layer = j == 0 ? ego[0] : others[0];
      layer.Forward(params,
                    ObsMap<T>(chunk + j * kObservationColumns, kObservationColumns, n,
                              Eigen::OuterStride<>(kObservationSize)),
                    s.hidden.middleCols(j * n, n));
    }
    s.embedded.resize(ego[1].out(), rows * n);
    ego[1].Forward(params, s.hidden.leftCols(n), s.embedded.leftCols(n));
    others[1].Forward(params, s.hidden.rightCols((rows - 1) * n),
                      s.embedded.rightCols((rows - 1) * n));
    const EgoAttention<T>& att = attention_;
    const int d = att.feature_size();
    s.keys.resize(d, rows * n);
    s.values.resize(d, rows * n);
    s.query.resize(d, n);
    att.key().Forward(params, s.embedded, s.keys);
    att.value().Forward(params, s.embedded, s.values);
    att.query().Forward(params, s.embedded.leftCols(n), s.query);
    ComputePresence(chunk, n, &s.present);
    s.heads.resize(d, n);
    const T* keys[kMaxAttentionRows];
    const T* values[kMaxAttentionRows];
    for (int b = 0; b < n; ++b) {
      for (int j = 0; j < rows; ++j) {
        keys[j] = s.keys.col(j * n + b).data();
        values[j] = s.values.col(j * n + b).data();
      }
      AttendOneSample(d, att.heads(), rows, s.query.col(b).data(), keys, values,
                      s.present.data() + rows * b, attention.col(b).data(), s.heads.col(b).data());
    }
    s.combined.resize(d, n);
    att.combine().Forward(params, s.heads, s.combined);
    features->resize(d, n);
    *features = (s.combined + s.embedded.leftCols(n)) * T(0.5);
  }

  const Matrix<T>& Forward(const T* params, const T* obs, int batch, ExtractorSlot* cache,
                           Matrix<T>* attention) const override {
    Cache& c = *cache->Get<Cache>();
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
    ego_.Forward(params, c.x0.leftCols(batch), &c.ego);
    others_.Forward(params, c.x0.rightCols((rows - 1) * batch), &c.others);
    attention_.Forward(params, c.ego.outputs.back(), c.others.outputs.back(), c.present.data(),
                       &c.attention);
    *attention = c.attention.p;
    return c.attention.features;
  }

  const Matrix<T>& Features(ExtractorSlot* cache) const override {
    return cache->Get<Cache>()->attention.features;
  }

  void Backward(const T* params, const Matrix<T>& d_features, ExtractorSlot* cache,
                T* grad) const override {
    Cache& c = *cache->Get<Cache>();
    const int rows = kObservationRows;
    const Eigen::Index batch = c.ego.outputs.back().cols();
    attention_.Backward(params, c.ego.outputs.back(), c.others.outputs.back(), c.present.data(),
                        d_features, &c.attention, grad, &c.d_e0, &c.d_eo);
    ego_.Backward(params, c.x0.leftCols(batch), c.d_e0, &c.ego, grad, nullptr);
    others_.Backward(params, c.x0.rightCols((rows - 1) * batch), c.d_eo, &c.others, grad,
                     nullptr);
  }

 private:
  struct Scratch : ExtractorState {
    Matrix<T> hidden, embedded, keys, values, query, heads, combined;
    std::vector<uint8_t> present;
  };
  struct Cache : ExtractorState {
    Matrix<T> x0;                  // (5 x N B) rows, slot-major
    std::vector<uint8_t> present;  // N x B, present[j + N b]
    MlpCache<T> ego, others;
    EgoAttentionCache<T> attention;
    Matrix<T> d_e0, d_eo;
  };

  Mlp<T> ego_, others_;
  EgoAttention<T> attention_;
};

const Architecture kEgoAttention = {
    proto::ARCH_EGO_ATTENTION,
    "ARCH_EGO_ATTENTION",
    /*configure=*/
    [](const proto::ModelConfig& config, const std::string& p, proto::ModelSpec* spec) {
      if (absl::Status s = CheckFieldRange(p, "attention_heads", config.attention_heads(), 1,
                                      config.feature_size());
          !s.ok()) {
        return s;
      }
      if (config.feature_size() % config.attention_heads() != 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            p, ".attention_heads must divide feature_size (", config.feature_size(), "), got ",
            config.attention_heads()));
      }
      if (absl::Status s = CheckFieldRange(p, "embedding_hidden_size", config.embedding_hidden_size(),
                                      1, kMaxLayerWidth);
          !s.ok()) {
        return s;
      }
      spec->set_attention_heads(config.attention_heads());
      spec->set_embedding_hidden_size(config.embedding_hidden_size());
      return absl::OkStatus();
    },
    /*to_config=*/
    [](const proto::ModelSpec& spec, proto::ModelConfig* config) {
      config->set_attention_heads(spec.attention_heads());
      config->set_embedding_hidden_size(spec.embedding_hidden_size());
    },
    /*add_tensors=*/
    [](const proto::ModelSpec& spec, TableBuilder* table) {
      const int d = spec.feature_size(), e = spec.embedding_hidden_size();
      for (const char* name : {"ego_embedding", "others_embedding"}) {
        table->AddDense(absl::StrCat(name, ".0"), kObservationColumns, e, true, kHiddenGain);
        table->AddDense(absl::StrCat(name, ".1"), e, d, true, kHiddenGain);
      }
      for (const char* name : {"attention.query", "attention.key", "attention.value",
                               "attention.combine"}) {
        table->AddDense(name, d, d, false, kHiddenGain);
      }
    },
    /*forward_macs=*/
    [](const proto::ModelSpec& spec) -> int64_t {
      const int64_t d = spec.feature_size(), e = spec.embedding_hidden_size();
      const int64_t n = kObservationRows;
      int64_t macs = n * (kObservationColumns * e + e * d);  // embeddings of all rows
      macs += (2 * n + 2) * d * d;                           // keys, values, the query, combine
      macs += 2 * n * d;                                     // scores and the weighted sum
      return macs;
    },
    /*backward_flops=*/
    [](const proto::ModelSpec& spec) -> int64_t {
      const int64_t d = spec.feature_size(), e = spec.embedding_hidden_size();
      const int64_t n = kObservationRows;
      int64_t backward = 2 * n * (kObservationColumns * e + 2 * e * d);
      backward += 2 * 2 * (2 * n + 2) * d * d;
      backward += 6 * n * d;  // dp, dv, dq, dk of the attention core
      return backward;
    },
    /*describe=*/
    [](const proto::ModelSpec& spec) {
      return absl::StrCat("ego-attention (", spec.attention_heads(),
                          spec.attention_heads() == 1 ? " head)" : " heads)");
    },
    /*describe_sizes=*/
    [](const proto::ModelSpec& spec) {
      return absl::StrCat("embedding hidden ", spec.embedding_hidden_size(), ", head dim ",
                          spec.feature_size() / spec.attention_heads());
    },
    /*observation_layers=*/
    [](const proto::ModelSpec&) {
      return std::vector<ObservationLayer>{{"ego_embedding.0", 0, false},
                                           {"others_embedding.0", 1, false}};
    },
    [](const proto::ModelSpec& spec) -> std::unique_ptr<Extractor<float>> {
      return std::make_unique<EgoAttentionExtractor<float>>(spec);
    },
    [](const proto::ModelSpec& spec) -> std::unique_ptr<Extractor<double>> {
      return std::make_unique<EgoAttentionExtractor<double>>(spec);
    },
};

// Every architecture, in enum order.
const Architecture* const kArchitectures[] = {&kMlp, &kEgoAttention};

}  // namespace

const Architecture* FindArchitecture(proto::Architecture id) {
  for (const Architecture* a : kArchitectures) {
    if (a->id == id) return a;
  }
  return nullptr;
}

std::string ArchitectureNames() {
  std::vector<std::string> names;
  for (const Architecture* a : kArchitectures) names.push_back(a->name);
  return absl::StrJoin(names, " or ");
}

template <>
std::unique_ptr<Extractor<float>> MakeExtractor<float>(const proto::ModelSpec& spec) {
  const Architecture* a = FindArchitecture(spec.architecture());
  AVDRL_CHECK(a != nullptr);
  return a->make_float(spec);
}

template <>
std::unique_ptr<Extractor<double>> MakeExtractor<double>(const proto::ModelSpec& spec) {
  const Architecture* a = FindArchitecture(spec.architecture());
  AVDRL_CHECK(a != nullptr);
  return a->make_double(spec);
}

}  // namespace avdrl::nn
