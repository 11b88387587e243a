// Starting a run: from the config's seed, or resumed from its run dir's latest checkpoint. Shared
// by avdrl-train and the distributed learner, so both start and resume identically.
#ifndef AVDRL_COMMON_RL_RUN_START_H_
#define AVDRL_COMMON_RL_RUN_START_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "common/rl/checkpoint.h"
#include "proto/model.pb.h"
#include "proto/run.pb.h"

namespace avdrl::rl {

// The name of the run's config copy in its run dir.
inline constexpr char kRunConfigName[] = "config.pbtxt";

struct RunStart {
  TrainingState state;
  std::optional<proto::ModelWeights> expert;  // set when the run has (or had) an imitation stage
  bool resumed = false;
};

// Creates run_dir if needed. Fresh (resume false): FailedPrecondition if run_dir already holds a
// checkpoint; initial parameters, Adam, counters and RNGs from config.train().seed(); the config is
// written to run_dir/config.pbtxt. Resume: NotFound without a checkpoint; InvalidArgument when the
// config is not SameRun as the checkpoint's, the model spec or the number of envs differ. Either
// way, an imitation phase without an expert in the checkpoint reads train.expert_checkpoint
// (InvalidArgument naming it when unusable). `spec` is the one built from config.model().
absl::StatusOr<RunStart> StartRun(const proto::RunConfig& config, const proto::ModelSpec& spec,
                                  const std::string& run_dir, const CheckpointStore& store,
                                  bool resume);

// Two configs describe the same run when they differ at most in train.total_env_steps,
// checkpoint_every_updates, keep_checkpoints and the service sections (learner, actor).
bool SameRun(const proto::RunConfig& a, const proto::RunConfig& b);

// A metrics.csv cell: 9 significant digits, "nan" for NaN.
std::string FormatMetricValue(double v);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_RUN_START_H_
