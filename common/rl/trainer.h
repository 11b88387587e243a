// The one-process trainer behind avdrl-train: env copies (ParallelCollector) feeding the training
// core (common/rl/training_core.h), which the distributed learner drives the same way from its
// actors' chunks.
//
//   [imitation stage, if configured]  collect T x E steps with the expert acting (the student
//       under DAgger), labelled by the expert; ImitationUpdater; until imitation_env_steps.
//   [PPO]  collect T x E steps with the student; PpoUpdater; until total_env_steps.
// Every update logs its diagnostics and episode statistics (spdlog: console and
// <run_dir>/train.log) and appends a row to <run_dir>/metrics.csv; every
// checkpoint_every_updates updates, and at the end, a checkpoint goes to <run_dir>/checkpoints/.
#ifndef AVDRL_COMMON_RL_TRAINER_H_
#define AVDRL_COMMON_RL_TRAINER_H_

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/rl/training_core.h"
#include "common/sim/vec_env.h"
#include "proto/run.pb.h"
#include "spdlog/logger.h"

namespace avdrl::rl {

struct TrainerOptions {
  std::string run_dir;
  // Continue the run in run_dir from checkpoints/latest.pb. The config must then equal the
  // checkpoint's except for train.total_env_steps, train.checkpoint_every_updates and
  // train.keep_checkpoints (so a run can be extended).
  bool resume = false;
  const std::atomic<bool>* stop = nullptr;  // when set, finish the update, checkpoint, return
  // When > 0, stop (with a checkpoint) once this many PPO env steps are done, without changing the
  // run's config: with a constant learning rate the result is the first part of the full run.
  int64_t stop_at_env_steps = 0;
  // Threads that step the env copies (ParallelCollector; capped at train.num_envs). A speed knob
  // only: the run is bit-identical for any value.
  int collect_threads = 1;
};

// Runs training to the end (or until *stop). REQUIRES: ValidateRunConfig(config) is OK.
// Errors: InvalidArgument for a config that does not match the resumed run or an unusable expert,
// FailedPrecondition when run_dir already holds a run and resume is off, file errors as returned.
absl::Status RunTraining(const proto::RunConfig& config, const TrainerOptions& options,
                         const std::shared_ptr<spdlog::logger>& log);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_TRAINER_H_
