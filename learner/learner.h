// The distributed learner: owns the run. It serves actors through LearnerServer (its network
// thread) and, on the calling thread, assembles batches from their chunks and trains with exactly
// the pieces avdrl-train uses (rl::ImitationUpdater, rl::PpoUpdater, rl::CheckpointStore, the same
// seeds), publishing every new version.
//
// Synchronous mode (learner.max_policy_lag 0): each version collects one batch from the actors
// active when it is published (listed in the broadcast): train.steps_per_env steps of each of their
// env copies, in chunks of learner.chunk_steps, assembled by env index then step. Given the same
// config, seed and actor layout the run is bit-identical whatever the timing (and equal to
// avdrl-train's when the actors cover all train.num_envs copies). An actor that dies drops out of
// the batch; one that joins contributes from the next version.
// Asynchronous mode (lag k > 0): actors never wait; a batch is any train.num_envs x
// train.steps_per_env steps of chunks at most k versions old, ordered by (actor, sequence).
//
// Run dir: config.pbtxt, checkpoints/ (ckpt-<version>.pb, the newest train.keep_checkpoints, and
// latest.pb), metrics.csv (a row per update), learner.log (the console log).
#ifndef AVDRL_LEARNER_LEARNER_H_
#define AVDRL_LEARNER_LEARNER_H_

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "common/service/transport.h"
#include "proto/run.pb.h"
#include "proto/wire.pb.h"
#include "spdlog/logger.h"

namespace avdrl::learner {

struct LearnerOptions {
  std::string run_dir;
  bool resume = false;
  // Set by signal handlers: finish (checkpoint and exit). checkpoint_now: write a checkpoint at
  // the next opportunity and go on (Slurm's USR1 before a requeue sets both).
  const std::atomic<bool>* stop = nullptr;
  std::atomic<bool>* checkpoint_now = nullptr;
  // Called once the sockets are bound, with the ports (tests bind tcp://127.0.0.1:*).
  std::function<void(int trajectory, int weights, int control)> on_bound;
  // Called once the learner owns the run dir (locked, sockets bound), before its first write
  // there; avdrl-learner opens learner.log here. May throw spdlog::spdlog_ex (reported as an
  // error).
  std::function<void()> on_run_dir_ready;
  // Monitoring hooks (Prometheus), called on the training thread: on_update after each update with
  // its metrics.csv row (column -> value, NaN where it does not apply); on_status from the training
  // loop, at most every 100 ms, with what GetStatus would answer (actors included).
  std::function<void(const std::map<std::string, double>& row)> on_update;
  std::function<void(const proto::Status& status)> on_status;
};

// Checks the service sections against the rest of the config (chunk_steps divides steps_per_env,
// min_envs <= num_envs, positive intervals ...). InvalidArgument naming the field.
absl::Status ValidateServiceConfig(const proto::RunConfig& config);

// Runs the learner to the end of training (or until *stop). REQUIRES: rl::ValidateRunConfig and
// ValidateServiceConfig pass. Errors: bind failures (Unavailable, naming the address), a run dir
// that holds a run without --resume (FailedPrecondition), checkpoint/config mismatches on resume.
// `transport` is bound by the learner (service::NewZmqLearnerTransport with
// LearnerTransportOptions::FromConfig(config.learner()) in avdrl-learner; a fake in tests).
absl::Status RunLearner(const proto::RunConfig& config, const LearnerOptions& options,
                        std::unique_ptr<service::LearnerTransport> transport,
                        const std::shared_ptr<spdlog::logger>& log);

// The metrics.csv header of the learner (LearnerMetricsColumns) is in learner/learner_report.h.

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_LEARNER_H_
