// The one training core of avdrl: what happens to a batch once it is collected, shared by
// avdrl-train (common/rl/trainer.cc, which collects it in-process) and the distributed learner
// (learner/learner.cc, which assembles it from actors' chunks).
//
//   TrainStep(batch, episodes):  the phase's update (ImitationUpdater or PpoUpdater, through the
//       observation normaliser), the counters, the version bump, the episode window, the typed
//       metrics row, and at the end of the imitation stage the switch to PPO (fresh optimiser,
//       empty window). The row is the update's: its phase and window are those before the switch.
//   CheckpointDue / SaveCheckpoint:  the checkpoint cadence (train.checkpoint_every_updates) and
//       the checkpoint file, atomically through CheckpointStore.
//   MetricsFile:  metrics.csv, a header and a row per update, flushed per row.
//
// The core holds no threads, sockets or clocks; its callers time their own collection and
// update and fill the row's timing columns (MetricsRow::SetTiming).
#ifndef AVDRL_COMMON_RL_TRAINING_CORE_H_
#define AVDRL_COMMON_RL_TRAINING_CORE_H_

#include <cmath>
#include <cstdint>
#include <deque>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/rl/imitation.h"
#include "common/rl/ppo.h"
#include "common/rl/rollout.h"
#include "common/rl/run_start.h"
#include "common/sim/vec_env.h"
#include "proto/checkpoint.pb.h"
#include "proto/run.pb.h"
#include "spdlog/logger.h"

namespace avdrl::rl {

// Summaries of the last `capacity` finished episodes (SB3's ep_info_buffer of 100).
class EpisodeWindow {
 public:
  explicit EpisodeWindow(size_t capacity = 100) : capacity_(capacity) {}
  void Add(const sim::EpisodeStats& stats);
  size_t size() const { return episodes_.size(); }
  double MeanReturn() const;      // NaN when empty
  double MeanLength() const;
  double CrashRate() const;
  double OffroadRate() const;
  double MeanSpeedMps() const;
  double MeanDistanceM() const;

 private:
  size_t capacity_;
  std::deque<sim::EpisodeStats> episodes_;
};

// One metrics.csv row of avdrl-train's columns (MetricsColumns() order); NaN where a column does
// not apply (the other phase's losses, the episode means of an update without episodes).
struct MetricsRow {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double policy_version = kNaN, phase = kNaN, env_steps = kNaN, imitation_env_steps = kNaN,
         wall_s = kNaN, steps_per_s = kNaN, collect_s = kNaN, update_s = kNaN,
         learning_rate = kNaN, policy_loss = kNaN, value_loss = kNaN, entropy = kNaN,
         approx_kl = kNaN, clip_fraction = kNaN, explained_variance = kNaN, grad_norm = kNaN,
         first_ratio_deviation = kNaN, early_stopped = kNaN, imitation_loss = kNaN,
         action_mse = kNaN, value_mse = kNaN, episodes = kNaN, ep_return_mean = kNaN,
         ep_length_mean = kNaN, ep_return_mean100 = kNaN, ep_length_mean100 = kNaN,
         crash_rate100 = kNaN, offroad_rate100 = kNaN, speed_mean100_mps = kNaN,
         distance_mean100_m = kNaN, log_std_mean = kNaN;

  // The values in MetricsColumns() order.
  std::vector<double> Values() const;
  // The timing columns: collection (or waiting for chunks), the update, the run's wall clock, and
  // the steps per second of collection and update together.
  void SetTiming(double collect_seconds, double update_seconds, double wall_seconds, int64_t steps);
};

// The metrics.csv header (one row per update; values of the other phase are NaN).
const std::vector<std::string>& MetricsColumns();

// metrics.csv: opened for a fresh run (header written) or appended to on resume; every row is
// flushed as it is written.
class MetricsFile {
 public:
  // Errors: Internal naming the path when it cannot be opened.
  absl::Status Open(const std::string& path, const std::vector<std::string>& columns, bool append);
  // REQUIRES: values.size() == the columns'. Cells as FormatMetricValue writes them.
  absl::Status Write(const std::vector<double>& values);

 private:
  std::string path_;
  size_t columns_ = 0;
  std::ofstream out_;
};

struct TrainStepResult {
  MetricsRow row;
  bool imitation_done = false;  // this update ended the imitation stage; PPO starts next
};

class TrainingCore {
 public:
  // state and expert: StartRun's (the expert only for a run with an imitation stage); the store
  // receives the checkpoints; log: where the warnings of an update go. The config must pass
  // ValidateRunConfig.
  // A state in the imitation phase whose imitation steps are done starts in PPO.
  static absl::StatusOr<std::unique_ptr<TrainingCore>> Create(
      const proto::RunConfig& config, TrainingState state,
      std::optional<proto::ModelWeights> expert, CheckpointStore* store,
      std::shared_ptr<spdlog::logger> log);

  TrainingCore(const TrainingCore&) = delete;
  TrainingCore& operator=(const TrainingCore&) = delete;

  const proto::ModelSpec& spec() const { return spec_; }
  const nn::PolicyNet<float>& net() const { return *net_; }
  TrainingState& state() { return state_; }
  const TrainingState& state() const { return state_; }
  const proto::TrainingCounters& counters() const { return state_.counters; }
  const std::optional<proto::ModelWeights>& expert() const { return expert_; }
  const EpisodeWindow& window() const { return window_; }
  bool imitating() const { return state_.counters.phase() == proto::PHASE_IMITATION; }
  // PPO has reached train.total_env_steps.
  bool Done() const;

  // One update on `batch`, collected with the current version: labelled by the expert in the
  // imitation stage, the student's own in PPO. `episodes`: those that finished in it. With
  // expect_on_policy, a first minibatch whose probability ratios deviate from 1 is logged as a
  // warning (the batch was not collected by this version). REQUIRES:
  // ValidateRolloutBatch(*batch, imitating()) is OK. The batch's observations are normalised in
  // place when the run normalises them.
  TrainStepResult TrainStep(RolloutBatch* batch, const std::vector<sim::EpisodeStats>& episodes,
                            bool expect_on_policy);

  // The checkpoint cadence: true after every train.checkpoint_every_updates-th update.
  bool CheckpointDue() const;
  // Writes the state at this version (CheckpointStore::Save). Errors as the store returns.
  absl::Status SaveCheckpoint();
  int64_t last_checkpoint_version() const { return last_checkpoint_version_; }
  // Marks the state just resumed from as checkpointed (nothing to write before the next update).
  void MarkCheckpointed() { last_checkpoint_version_ = state_.counters.policy_version(); }
  bool HasUnsavedUpdates() const { return state_.counters.policy_version() != last_checkpoint_version_; }

 private:
  TrainingCore(const proto::RunConfig& config, proto::ModelSpec spec, nn::PolicyNet<float> net,
               TrainingState state, std::optional<proto::ModelWeights> expert,
               CheckpointStore* store, std::shared_ptr<spdlog::logger> log);
  void AddEpisodes(const std::vector<sim::EpisodeStats>& episodes, MetricsRow* row);

  const proto::RunConfig config_;
  const proto::ModelSpec spec_;
  std::optional<nn::PolicyNet<float>> net_;
  TrainingState state_;
  std::optional<proto::ModelWeights> expert_;
  CheckpointStore* store_;
  std::shared_ptr<spdlog::logger> log_;
  PpoUpdater ppo_;
  ImitationUpdater imitation_;
  EpisodeWindow window_;
  int64_t last_checkpoint_version_ = -1;
};

// The log lines both training processes write: a resumed run's notes and where it resumed, and the
// run's end ("done" or "stopped" with its counters and seconds).
void LogResume(const RunStart& start, const proto::TrainingCounters& counters, spdlog::logger& log);
void LogEnd(bool stopped, const proto::TrainingCounters& counters, double seconds, spdlog::logger& log);

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_TRAINING_CORE_H_
