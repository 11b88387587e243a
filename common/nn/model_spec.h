// Model specs: from a ModelConfig to the ModelSpec with its tensor table (proto/model.proto), and
// the checks that a stored spec is one this code builds. docs/model.md describes every tensor.
#ifndef AVDRL_COMMON_NN_MODEL_SPEC_H_
#define AVDRL_COMMON_NN_MODEL_SPEC_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/sim/shapes.h"
#include "proto/model.pb.h"
#include "proto/train.pb.h"

namespace avdrl::nn {

// The observation and action shapes every model has (the simulator's, common/sim/observation.h).
inline constexpr int kObservationRows = sim::kObsRows;
inline constexpr int kObservationColumns = sim::kObsCols;
inline constexpr int kObservationSize = sim::kObsSize;
inline constexpr int kPresenceColumn = 0;
inline constexpr float kPresenceThreshold = 0.5f;  // rl-agents: mask = presence < 0.5
inline constexpr int kActionDim = sim::kActionDim;  // (throttle, steering)

// Validates `config` (errors are InvalidArgument naming the field as "<field_prefix>.<name>",
// e.g. "model.attention_heads") and builds the spec: sizes, tensor table, parameter count.
absl::StatusOr<proto::ModelSpec> MakeModelSpec(const proto::ModelConfig& config,
                                               const std::string& field_prefix = "model");

// OK when `spec` is exactly what MakeModelSpec builds for its sizes (a checkpoint's spec is
// checked with this before its parameters are used). InvalidArgument otherwise, naming the
// first difference.
absl::Status ValidateModelSpec(const proto::ModelSpec& spec);

// The ModelConfig whose MakeModelSpec gives `spec` (the inverse, for valid specs).
proto::ModelConfig ModelConfigFromSpec(const proto::ModelSpec& spec);

// The tensor called `name`, or null.
const proto::TensorInfo* FindTensor(const proto::ModelSpec& spec, const std::string& name);

// Floating-point operations per sample (a multiply-add counts 2): the forward pass, and forward
// plus backward as training runs it (no gradient with respect to the observation). Dense layers
// and the attention's dot products are counted; biases, activations and the softmax are not.
int64_t ForwardFlopsPerSample(const proto::ModelSpec& spec);
int64_t TrainFlopsPerSample(const proto::ModelSpec& spec);

// "ego-attention (2 heads)" / "MLP baseline" (common/nn/architecture.h has every model type).
std::string DescribeArchitecture(const proto::ModelSpec& spec);
// The extractor's sizes: "embedding hidden 64, head dim 32" / "MLP hidden 64".
std::string DescribeArchitectureSizes(const proto::ModelSpec& spec);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_MODEL_SPEC_H_
