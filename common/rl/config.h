// Loading and validating a RunConfig (proto/run.proto) once, at the edge: unknown fields are
// errors (ReadTextProtoFile), out-of-range values are InvalidArgument errors naming the field
// ("ppo.clip_range must be in (0, 10], got 20").
#ifndef AVDRL_COMMON_RL_CONFIG_H_
#define AVDRL_COMMON_RL_CONFIG_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/run.pb.h"

namespace avdrl::rl {

// Checks every section: sim (sim::SimParams::FromProto), model (nn::MakeModelSpec), ppo,
// imitation and train, and the constraints between them.
absl::Status ValidateRunConfig(const proto::RunConfig& config);

// Changes to a RunConfig given on a command line: `--set FIELD=VALUE` (repeatable, applied in
// order, protobuf field paths from the RunConfig: "ppo.learning_rate=1e-4") and `--seed N`
// (train.seed, applied last).
struct ConfigOverrides {
  std::vector<std::string> sets;
  std::optional<uint64_t> seed;

  bool empty() const { return sets.empty() && !seed.has_value(); }
  // "--set a=1 --set b=2 --seed 3", for logs.
  std::string ToString() const;
};

// Applies the overrides to `config` (InvalidArgument naming the assignment on a bad path or value)
// and validates the result: an out-of-range value from --set is reported as "--set FIELD=VALUE:
// <the message the file would have given>". `source` names where `config` came from, for errors
// that are not about an override.
absl::Status ApplyConfigOverrides(const ConfigOverrides& overrides, const std::string& source,
                                  proto::RunConfig* config);

// Reads a text-format RunConfig, applies `overrides` and validates it. Errors name the file (or
// the override).
absl::StatusOr<proto::RunConfig> LoadRunConfig(const std::string& path,
                                               const ConfigOverrides& overrides = {});

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_CONFIG_H_
