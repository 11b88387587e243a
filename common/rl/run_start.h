// Starting a run: from the config's seed, or resumed from its run dir's latest checkpoint. Shared
// by avdrl-train and the distributed learner, so both start and resume identically.
#ifndef AVDRL_COMMON_RL_RUN_START_H_
#define AVDRL_COMMON_RL_RUN_START_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/rl/checkpoint.h"
#include "proto/model.pb.h"
#include "proto/run.pb.h"

namespace avdrl::rl {

// The name of the run's config copy in its run dir.
inline constexpr char kRunConfigName[] = "config.pbtxt";

// An exclusive lock on a run dir (flock on RUN_DIR/.lock, which records the holder's pid), held by
// the one trainer or learner that writes it; released when destroyed or the process dies.
class RunDirLock {
 public:
  // FailedPrecondition naming the holder's pid when another process holds it.
  static absl::StatusOr<std::unique_ptr<RunDirLock>> Acquire(const std::string& run_dir);
  ~RunDirLock();
  RunDirLock(const RunDirLock&) = delete;
  RunDirLock& operator=(const RunDirLock&) = delete;

 private:
  explicit RunDirLock(int fd) : fd_(fd) {}
  int fd_;
};

struct RunStart {
  std::unique_ptr<RunDirLock> lock;  // hold it for as long as the run writes its dir
  TrainingState state;
  std::optional<proto::ModelWeights> expert;  // set when the run has (or had) an imitation stage
  bool resumed = false;
  // Resume: the policy version resumed at, and what the caller should log: checkpoints passed
  // over as invalid (latest.pb corrupt, ...), temporaries of interrupted writes removed, rows of
  // metrics.csv after the checkpoint's version dropped (they are redone).
  int64_t resumed_version = 0;
  std::string resumed_from;  // the checkpoint file read
  std::vector<std::string> notes;
};

// Creates run_dir if needed and locks it (RunDirLock) before anything in it is read; writes
// nothing else (CommitRunStart does, once the caller is ready to run). Fresh (resume false):
// FailedPrecondition if run_dir already holds a checkpoint; initial parameters, Adam, counters and
// RNGs from config.train().seed(). Resume: the newest valid checkpoint (latest.pb, else the
// numbered ones newest first: CheckpointStore::ReadNewestValid); NotFound without a checkpoint;
// InvalidArgument when the config is not SameRun as the checkpoint's, the model spec or the number
// of envs differ. Either way, an imitation phase without an expert in the checkpoint reads
// train.expert_checkpoint (InvalidArgument naming it when unusable); a fresh run with
// imitation.inherit_log_std then takes the expert's log-std (InheritLogStd). `spec` is the one
// built from config.model().
absl::StatusOr<RunStart> StartRun(const proto::RunConfig& config, const proto::ModelSpec& spec,
                                  const std::string& run_dir, const CheckpointStore& store,
                                  bool resume);

// Sets the log-std tensor of `params` (laid out by `spec`) to the expert's (imitation.inherit_log_std;
// StartRun calls it for a fresh run with an imitation stage). InvalidArgument when either model has
// no log-std tensor or their shapes differ.
absl::Status InheritLogStd(const proto::ModelWeights& expert, const proto::ModelSpec& spec,
                           std::vector<float>* params);

// The run dir's first writes, after StartRun and whatever else must succeed before the run may
// touch its dir (the learner binds its sockets first): a fresh run writes run_dir/config.pbtxt; a
// resumed one removes the temporaries of interrupted checkpoint writes and cuts metrics.csv back
// to the checkpoint's version, adding what it did to start->notes.
absl::Status CommitRunStart(const proto::RunConfig& config, const std::string& run_dir,
                            const CheckpointStore& store, RunStart* start);

// Two configs describe the same run when they differ at most in train.total_env_steps,
// checkpoint_every_updates, keep_checkpoints and the service sections (learner, actor).
bool SameRun(const proto::RunConfig& a, const proto::RunConfig& b);

// Drops the rows of a metrics.csv whose policy_version is above `version` (and torn rows), so
// that a resumed run does not repeat the versions it redoes. Returns how many were dropped (0
// when the file does not exist); rewrites the file atomically.
absl::StatusOr<int> TruncateMetricsCsv(const std::string& path, int64_t version);

// A metrics.csv cell: 9 significant digits, "nan" for NaN.
std::string FormatMetricValue(double v);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_RUN_START_H_
