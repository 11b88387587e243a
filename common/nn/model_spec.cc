#include "common/nn/model_spec.h"

#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/nn/architecture.h"
#include "common/nn/check.h"

namespace avdrl::nn {
namespace {

// Orthogonal-init gains of the heads' output layers (SB3 ActorCriticPolicy with ortho_init:
// docs/training.md section 12.2); the hidden layers' is architecture.h's kHiddenGain.
constexpr double kPolicyOutputGain = 0.01;  // action_net
constexpr double kValueOutputGain = 1.0;    // value_net

// Size limits of the config fields (generous; they only keep typos from allocating gigabytes).
constexpr int kMaxHeadLayers = 8;
constexpr float kMinLogStdInit = -20.0f;
constexpr float kMaxLogStdInit = 2.0f;

void BuildTable(const Architecture& arch, proto::ModelSpec* spec) {
  spec->clear_tensors();
  TableBuilder table(spec);
  const int d = spec->feature_size();
  arch.add_tensors(*spec, &table);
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

const Architecture& ArchitectureOf(const proto::ModelSpec& spec) {
  const Architecture* a = FindArchitecture(spec.architecture());
  AVDRL_CHECK(a != nullptr);  // a spec from MakeModelSpec names a known architecture
  return *a;
}

}  // namespace

absl::StatusOr<proto::ModelSpec> MakeModelSpec(const proto::ModelConfig& config,
                                               const std::string& field_prefix) {
  const std::string& p = field_prefix;
  const Architecture* arch = FindArchitecture(config.architecture());
  if (arch == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(p, ".architecture must be ", ArchitectureNames()));
  }
  if (absl::Status s = CheckFieldRange(p, "feature_size", config.feature_size(), 1, kMaxLayerWidth);
      !s.ok()) {
    return s;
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
  spec.set_attention_heads(0);
  spec.set_embedding_hidden_size(0);
  spec.set_mlp_hidden_size(0);
  if (absl::Status s = arch->configure(config, p, &spec); !s.ok()) return s;
  if (absl::Status s = CheckFieldRange(p, "head_hidden_layers", config.head_hidden_layers(), 0,
                                       kMaxHeadLayers);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckFieldRange(p, "head_hidden_size", config.head_hidden_size(), 1,
                                       kMaxLayerWidth);
      !s.ok()) {
    return s;
  }
  if (!(config.log_std_init() >= kMinLogStdInit && config.log_std_init() <= kMaxLogStdInit)) {
    return absl::InvalidArgumentError(absl::StrCat(p, ".log_std_init must be in [",
                                                   kMinLogStdInit, ", ", kMaxLogStdInit,
                                                   "], got ", config.log_std_init()));
  }
  spec.set_head_hidden_layers(config.head_hidden_layers());
  spec.set_head_hidden_size(config.head_hidden_size());
  spec.set_log_std_init(config.log_std_init());
  BuildTable(*arch, &spec);
  return spec;
}

proto::ModelConfig ModelConfigFromSpec(const proto::ModelSpec& spec) {
  proto::ModelConfig config;
  config.set_architecture(spec.architecture());
  config.set_feature_size(spec.feature_size());
  if (const Architecture* arch = FindArchitecture(spec.architecture())) {
    arch->to_config(spec, &config);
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
  if (spec.attention_heads() != rebuilt->attention_heads() ||
      spec.embedding_hidden_size() != rebuilt->embedding_hidden_size() ||
      spec.mlp_hidden_size() != rebuilt->mlp_hidden_size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "spec sizes (attention_heads ", spec.attention_heads(), ", embedding_hidden_size ",
        spec.embedding_hidden_size(), ", mlp_hidden_size ", spec.mlp_hidden_size(),
        ") are not those of its architecture (", rebuilt->attention_heads(), ", ",
        rebuilt->embedding_hidden_size(), ", ", rebuilt->mlp_hidden_size(), ")"));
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
  const int64_t macs =
      HeadMacs(spec, kActionDim) + HeadMacs(spec, 1) + ArchitectureOf(spec).forward_macs(spec);
  return 2 * macs;
}

int64_t TrainFlopsPerSample(const proto::ModelSpec& spec) {
  // Backward: every dense layer computes dW (as many MACs as its forward) and, except the layers
  // reading the observation, dx (as many again).
  const int64_t head_macs = HeadMacs(spec, kActionDim) + HeadMacs(spec, 1);
  const int64_t backward = 2 * (2 * head_macs) + ArchitectureOf(spec).backward_flops(spec);
  return ForwardFlopsPerSample(spec) + backward;
}

std::string DescribeArchitecture(const proto::ModelSpec& spec) {
  return ArchitectureOf(spec).describe(spec);
}

std::string DescribeArchitectureSizes(const proto::ModelSpec& spec) {
  return ArchitectureOf(spec).describe_sizes(spec);
}

}  // namespace avdrl::nn
