#include "common/nn/model_spec.h"

#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"

namespace avdrl::nn {
namespace {

// Orthogonal-init gains (SB3 ActorCriticPolicy with ortho_init: docs/training.md section 12.2).
const double kHiddenGain = std::sqrt(2.0);  // feature extractor and head hidden layers
constexpr double kPolicyOutputGain = 0.01;  // action_net
constexpr double kValueOutputGain = 1.0;    // value_net

// Size limits of the config fields (generous; they only keep typos from allocating gigabytes).
constexpr int kMaxWidth = 4096;
constexpr int kMaxMlpHidden = 16384;
constexpr int kMaxHeadLayers = 8;
constexpr float kMinLogStdInit = -20.0f;
constexpr float kMaxLogStdInit = 2.0f;

class TableBuilder {
 public:
  explicit TableBuilder(proto::ModelSpec* spec) : spec_(spec) {}

  // A dense layer's weight [in, out] and, if `bias`, its bias [out].
  void AddDense(const std::string& name, int in, int out, bool bias, double gain) {
    Add(name + ".weight", {in, out}, proto::ROLE_WEIGHT, gain);
    if (bias) Add(name + ".bias", {out}, proto::ROLE_BIAS, 0.0);
  }
  void AddMlpHead(const std::string& name, int in, int hidden_layers, int hidden, int out,
                  double out_gain) {
    int width = in;
    for (int l = 0; l < hidden_layers; ++l) {
      AddDense(absl::StrCat(name, ".", l), width, hidden, true, kHiddenGain);
      width = hidden;
    }
    AddDense(name + ".out", width, out, true, out_gain);
  }
  void Add(const std::string& name, const std::vector<int64_t>& shape, proto::TensorRole role,
           double gain) {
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
  int64_t offset() const { return offset_; }

 private:
  proto::ModelSpec* spec_;
  int64_t offset_ = 0;
};

absl::Status CheckRange(const std::string& prefix, const char* field, int64_t value, int64_t lo,
                        int64_t hi) {
  if (value < lo || value > hi) {
    return absl::InvalidArgumentError(absl::StrCat(prefix, ".", field, " must be in [", lo, ", ",
                                                   hi, "], got ", value));
  }
  return absl::OkStatus();
}

void BuildTable(proto::ModelSpec* spec) {
  spec->clear_tensors();
  TableBuilder table(spec);
  const int d = spec->feature_size();
  if (spec->architecture() == proto::ARCH_MLP) {
    table.AddDense("extractor.0", kObservationSize, spec->mlp_hidden_size(), true, kHiddenGain);
    table.AddDense("extractor.1", spec->mlp_hidden_size(), d, true, kHiddenGain);
  } else {
    const int e = spec->embedding_hidden_size();
    for (const char* name : {"ego_embedding", "others_embedding"}) {
      table.AddDense(absl::StrCat(name, ".0"), kObservationColumns, e, true, kHiddenGain);
      table.AddDense(absl::StrCat(name, ".1"), e, d, true, kHiddenGain);
    }
    for (const char* name : {"attention.query", "attention.key", "attention.value",
                             "attention.combine"}) {
      table.AddDense(name, d, d, false, kHiddenGain);
    }
  }
  table.AddMlpHead("policy", d, spec->head_hidden_layers(), spec->head_hidden_size(), kActionDim,
                   kPolicyOutputGain);
  table.AddMlpHead("value", d, spec->head_hidden_layers(), spec->head_hidden_size(), 1,
                   kValueOutputGain);
  table.Add("log_std", {kActionDim}, proto::ROLE_LOG_STD, 0.0);
  spec->set_parameter_count(table.offset());
}

int64_t HeadMacs(const proto::ModelSpec& spec, int out) {
  int64_t macs = 0;
  int width = spec.feature_size();
  for (int l = 0; l < spec.head_hidden_layers(); ++l) {
    macs += int64_t{width} * spec.head_hidden_size();
    width = spec.head_hidden_size();
  }
  return macs + int64_t{width} * out;
}

}  // namespace

absl::StatusOr<proto::ModelSpec> MakeModelSpec(const proto::ModelConfig& config,
                                               const std::string& field_prefix) {
  const std::string& p = field_prefix;
  if (config.architecture() != proto::ARCH_MLP &&
      config.architecture() != proto::ARCH_EGO_ATTENTION) {
    return absl::InvalidArgumentError(
        absl::StrCat(p, ".architecture must be ARCH_MLP or ARCH_EGO_ATTENTION"));
  }
  const bool attention = config.architecture() == proto::ARCH_EGO_ATTENTION;
  if (absl::Status s = CheckRange(p, "feature_size", config.feature_size(), 1, kMaxWidth); !s.ok()) {
    return s;
  }
  if (attention) {
    if (absl::Status s = CheckRange(p, "attention_heads", config.attention_heads(), 1,
                                    config.feature_size());
        !s.ok()) {
      return s;
    }
    if (config.feature_size() % config.attention_heads() != 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          p, ".attention_heads must divide feature_size (", config.feature_size(), "), got ",
          config.attention_heads()));
    }
    if (absl::Status s = CheckRange(p, "embedding_hidden_size", config.embedding_hidden_size(), 1,
                                    kMaxWidth);
        !s.ok()) {
      return s;
    }
  } else {
    if (absl::Status s = CheckRange(p, "mlp_hidden_size", config.mlp_hidden_size(), 1,
                                    kMaxMlpHidden);
        !s.ok()) {
      return s;
    }
  }
  if (absl::Status s = CheckRange(p, "head_hidden_layers", config.head_hidden_layers(), 0,
                                  kMaxHeadLayers);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckRange(p, "head_hidden_size", config.head_hidden_size(), 1, kMaxWidth);
      !s.ok()) {
    return s;
  }
  if (!(config.log_std_init() >= kMinLogStdInit && config.log_std_init() <= kMaxLogStdInit)) {
    return absl::InvalidArgumentError(absl::StrCat(p, ".log_std_init must be in [",
                                                   kMinLogStdInit, ", ", kMaxLogStdInit,
                                                   "], got ", config.log_std_init()));
  }

  proto::ModelSpec spec;
  spec.set_format_version(1);
  spec.set_architecture(config.architecture());
  spec.set_observation_rows(kObservationRows);
  spec.set_observation_columns(kObservationColumns);
  spec.set_presence_column(kPresenceColumn);
  spec.set_presence_threshold(kPresenceThreshold);
  spec.set_action_dim(kActionDim);
  spec.set_feature_size(config.feature_size());
  spec.set_attention_heads(attention ? config.attention_heads() : 0);
  spec.set_embedding_hidden_size(attention ? config.embedding_hidden_size() : 0);
  spec.set_mlp_hidden_size(attention ? 0 : config.mlp_hidden_size());
  spec.set_head_hidden_layers(config.head_hidden_layers());
  spec.set_head_hidden_size(config.head_hidden_size());
  spec.set_log_std_init(config.log_std_init());
  BuildTable(&spec);
  return spec;
}

proto::ModelConfig ModelConfigFromSpec(const proto::ModelSpec& spec) {
  proto::ModelConfig config;
  config.set_architecture(spec.architecture());
  config.set_feature_size(spec.feature_size());
  if (spec.architecture() == proto::ARCH_EGO_ATTENTION) {
    config.set_attention_heads(spec.attention_heads());
    config.set_embedding_hidden_size(spec.embedding_hidden_size());
  } else {
    config.set_mlp_hidden_size(spec.mlp_hidden_size());
  }
  config.set_head_hidden_layers(spec.head_hidden_layers());
  config.set_head_hidden_size(spec.head_hidden_size());
  config.set_log_std_init(spec.log_std_init());
  return config;
}

absl::Status ValidateModelSpec(const proto::ModelSpec& spec) {
  if (spec.format_version() != 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("spec.format_version ", spec.format_version(), " is not supported (1 is)"));
  }
  if (spec.observation_rows() != kObservationRows ||
      spec.observation_columns() != kObservationColumns ||
      spec.presence_column() != kPresenceColumn ||
      spec.presence_threshold() != kPresenceThreshold || spec.action_dim() != kActionDim) {
    return absl::InvalidArgumentError(absl::StrCat(
        "spec observation/action shape (", spec.observation_rows(), "x",
        spec.observation_columns(), ", presence column ", spec.presence_column(), " < ",
        spec.presence_threshold(), ", action_dim ", spec.action_dim(), ") is not the simulator's (",
        kObservationRows, "x", kObservationColumns, ", ", kPresenceColumn, " < ",
        kPresenceThreshold, ", ", kActionDim, ")"));
  }
  absl::StatusOr<proto::ModelSpec> rebuilt = MakeModelSpec(ModelConfigFromSpec(spec), "spec");
  if (!rebuilt.ok()) return rebuilt.status();
  if (spec.parameter_count() != rebuilt->parameter_count()) {
    return absl::InvalidArgumentError(absl::StrCat("spec.parameter_count is ",
                                                   spec.parameter_count(), ", the sizes give ",
                                                   rebuilt->parameter_count()));
  }
  if (spec.tensors_size() != rebuilt->tensors_size()) {
    return absl::InvalidArgumentError(absl::StrCat("spec has ", spec.tensors_size(),
                                                   " tensors, the sizes give ",
                                                   rebuilt->tensors_size()));
  }
  for (int k = 0; k < spec.tensors_size(); ++k) {
    const proto::TensorInfo& a = spec.tensors(k);
    const proto::TensorInfo& b = rebuilt->tensors(k);
    bool same = a.name() == b.name() && a.offset() == b.offset() && a.role() == b.role() &&
                a.shape_size() == b.shape_size();
    for (int s = 0; same && s < a.shape_size(); ++s) same = a.shape(s) == b.shape(s);
    if (!same) {
      return absl::InvalidArgumentError(absl::StrCat("spec tensor ", k, " ('", a.name(),
                                                     "') differs from the expected '", b.name(),
                                                     "' (name, shape, offset or role)"));
    }
  }
  return absl::OkStatus();
}

const proto::TensorInfo* FindTensor(const proto::ModelSpec& spec, const std::string& name) {
  for (const proto::TensorInfo& t : spec.tensors()) {
    if (t.name() == name) return &t;
  }
  return nullptr;
}

int64_t ForwardFlopsPerSample(const proto::ModelSpec& spec) {
  const int64_t d = spec.feature_size();
  int64_t macs = HeadMacs(spec, kActionDim) + HeadMacs(spec, 1);
  if (spec.architecture() == proto::ARCH_MLP) {
    macs += int64_t{kObservationSize} * spec.mlp_hidden_size() + spec.mlp_hidden_size() * d;
  } else {
    const int64_t e = spec.embedding_hidden_size();
    const int64_t n = kObservationRows;
    macs += n * (kObservationColumns * e + e * d);  // embeddings of all rows
    macs += (2 * n + 2) * d * d;                    // keys, values, the query, combine
    macs += 2 * n * d;                              // scores and the weighted sum
  }
  return 2 * macs;
}

int64_t TrainFlopsPerSample(const proto::ModelSpec& spec) {
  // Backward: every dense layer computes dW (as many MACs as its forward) and, except the layers
  // reading the observation, dx (as many again).
  const int64_t d = spec.feature_size();
  const int64_t head_macs = HeadMacs(spec, kActionDim) + HeadMacs(spec, 1);
  int64_t backward = 2 * (2 * head_macs);
  if (spec.architecture() == proto::ARCH_MLP) {
    const int64_t first = int64_t{kObservationSize} * spec.mlp_hidden_size();
    const int64_t second = spec.mlp_hidden_size() * d;
    backward += 2 * (first + 2 * second);
  } else {
    const int64_t e = spec.embedding_hidden_size();
    const int64_t n = kObservationRows;
    backward += 2 * n * (kObservationColumns * e + 2 * e * d);
    backward += 2 * 2 * (2 * n + 2) * d * d;
    backward += 6 * n * d;  // dp, dv, dq, dk of the attention core
  }
  return ForwardFlopsPerSample(spec) + backward;
}

std::string DescribeArchitecture(const proto::ModelSpec& spec) {
  if (spec.architecture() == proto::ARCH_MLP) return "MLP baseline";
  return absl::StrCat("ego-attention (", spec.attention_heads(),
                      spec.attention_heads() == 1 ? " head)" : " heads)");
}

}  // namespace avdrl::nn
