// Loading and validating a RunConfig (proto/run.proto) once, at the edge: unknown fields are
// errors (ReadTextProtoFile), out-of-range values are InvalidArgument errors naming the field
// ("ppo.clip_range must be in (0, 10], got 20").
#ifndef AVDRL_COMMON_RL_CONFIG_H_
#define AVDRL_COMMON_RL_CONFIG_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/run.pb.h"

namespace avdrl::rl {

// Checks every section: sim (sim::SimParams::FromProto), model (nn::MakeModelSpec), ppo,
// imitation and train, and the constraints between them.
absl::Status ValidateRunConfig(const proto::RunConfig& config);

// Reads a text-format RunConfig and validates it. Errors name the file.
absl::StatusOr<proto::RunConfig> LoadRunConfig(const std::string& path);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_CONFIG_H_
