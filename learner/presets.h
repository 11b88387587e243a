// Run configs built into the binaries (deploy/configs/*.pbtxt at build time), so that a learner
// can start without any file: `avdrl-learner --preset paper`.
#ifndef AVDRL_LEARNER_PRESETS_H_
#define AVDRL_LEARNER_PRESETS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "proto/run.pb.h"

namespace avdrl::learner {

// The preset names ("paper", "paper_baseline").
std::vector<std::string> PresetNames();

// The preset's text, or NotFound listing the names.
absl::StatusOr<std::string> PresetText(const std::string& name);

// Parsed and validated (rl::ValidateRunConfig).
absl::StatusOr<proto::RunConfig> LoadPreset(const std::string& name);

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_PRESETS_H_
