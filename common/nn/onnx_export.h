// ONNX export of a policy network (docs/model.md, "ONNX"): the forward pass of section 4 as a
// standard ONNX graph (opset 13, the ONNX protobuf schema of Debian's libonnx-dev), so that the AV
// stacks that load ONNX can run an avdrl policy.
//
//   input   obs        float32 [N, 7, 5]   the observation, rows = slots, columns = features
//   outputs mean       float32 [N, 2]      the action mean (throttle, steering), unclipped
//           log_std    float32 [N, 2]      the state-independent log standard deviation
//           value      float32 [N, 1]      the critic's estimate
//           attention  float32 [N, H, 7]   each head's weights (ego-attention models only)
//
// Absent rows (presence < the spec's threshold) are masked as rl-agents does (scores filled with
// -1e9 before the softmax), which gives the same weights as avdrl's exclusion (docs/model.md 4.2).
#ifndef AVDRL_COMMON_NN_ONNX_EXPORT_H_
#define AVDRL_COMMON_NN_ONNX_EXPORT_H_

#include <string>

#include "absl/status/statusor.h"
#include "onnx/onnx_pb.h"  // with ONNX_ML: the onnx-ml schema (avdrl_nn_onnx defines it)
#include "proto/model.pb.h"

namespace avdrl::nn {

inline constexpr int kOnnxOpset = 13;

// The model of `spec` with parameters `params` (spec.parameter_count() floats). InvalidArgument
// when the spec does not validate (ValidateModelSpec) or lacks a tensor the graph needs.
absl::StatusOr<onnx::ModelProto> ExportOnnx(const proto::ModelSpec& spec, const float* params,
                                            const std::string& doc = "");

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_ONNX_EXPORT_H_
