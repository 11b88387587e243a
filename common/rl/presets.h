// Run configs built into the binaries (deploy/configs/<name>.pbtxt at build time, the list in
// common/rl/CMakeLists.txt), so that a run can start without any file: `avdrl-learner --preset
// paper`, `avdrl-train --preset paper_baseline`, `avdrl-evaluator run --policy idm` (the paper's
// highway).
#ifndef AVDRL_COMMON_RL_PRESETS_H_
#define AVDRL_COMMON_RL_PRESETS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/rl/config.h"
#include "proto/run.pb.h"

namespace avdrl::rl {

// The preset names ("paper", "paper_baseline", ...), in the order they are listed.
std::vector<std::string> PresetNames();

// The preset's text, or NotFound listing the names.
absl::StatusOr<std::string> PresetText(const std::string& name);

// Parsed and validated (rl::ValidateRunConfig).
absl::StatusOr<proto::RunConfig> LoadPreset(const std::string& name);

// The RunConfig a command line names: the file `path` or the preset `preset` (exactly one of them
// non-empty; InvalidArgument otherwise), with `overrides` applied and the result validated
// (LoadRunConfig / ApplyConfigOverrides).
absl::StatusOr<proto::RunConfig> LoadConfigOrPreset(const std::string& path, const std::string& preset,
                                                    const ConfigOverrides& overrides = {});

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_PRESETS_H_
