// What the learner reports about its run, apart from the training thread's loop (learner.cc):
//   - metrics.csv: a row per update, avdrl-train's columns (rl::MetricsRow) then the service's
//     (ServiceRow), passed to the on_update hook too;
//   - the live status behind GetStatus (LearnerState::status) and the on_status hook;
//   - the console progress line every learner.progress_interval_s.
// No sockets or threads; unit-tested in tests/learner/learner_report_test.cc.
#ifndef AVDRL_LEARNER_LEARNER_REPORT_H_
#define AVDRL_LEARNER_LEARNER_REPORT_H_

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/rl/training_core.h"
#include "common/service/messages.h"
#include "learner/learner_state.h"
#include "proto/run.pb.h"
#include "proto/wire.pb.h"
#include "spdlog/logger.h"

namespace avdrl::learner {

// The columns the learner adds to avdrl-train's: the policy lag of the batch's chunks, the actors,
// the env copies in the batch, the seconds waited for it, the synchronous batches begun again so
// far (learner.batch_timeout_s), and the rejected messages by reason (service::Reject order).
struct ServiceRow {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double lag_min = kNaN, lag_mean = kNaN, lag_max = kNaN, actors_alive = kNaN,
         envs_in_batch = kNaN, wait_s = kNaN, batches_restarted = kNaN;
  std::array<double, service::kNumRejects> dropped{};

  // Values in ServiceColumns() order. SetLags: min, mean and max of the chunks' lags (NaN if none).
  std::vector<double> Values() const;
  void SetLags(const std::vector<int64_t>& lags);
};
const std::vector<std::string>& ServiceColumns();

// The learner's metrics.csv header: avdrl-train's columns, then the service's.
const std::vector<std::string>& LearnerMetricsColumns();

class LearnerReporter {
 public:
  using UpdateHook = std::function<void(const std::map<std::string, double>& row)>;
  using StatusHook = std::function<void(const proto::Status& status)>;

  LearnerReporter(const proto::RunConfig& config, std::string run_dir, UpdateHook on_update,
                  StatusHook on_status, std::shared_ptr<spdlog::logger> log);

  // Opens <run_dir>/metrics.csv (appending on resume when it exists).
  absl::Status OpenMetrics(bool append);
  // One update: its row written (column -> value to on_update) and kept for status and progress.
  absl::Status OnUpdate(const rl::MetricsRow& row, const ServiceRow& service);
  // A checkpoint written (or resumed from): its path, version and the versions the store keeps.
  void OnCheckpoint(const std::string& path, int64_t version, std::vector<int64_t> kept);

  // Refreshes state->status (taking state->mu) with the counters, the steps per second, the last
  // checkpoint and the last update's training return and crash rate (cleared before the first
  // episode); calls on_status (outside the lock) at most every 100 ms, and when done.
  void UpdateStatus(LearnerState* state, const proto::TrainingCounters& counters, bool done);
  // Every learner.progress_interval_s: the steps per second (from `seen_steps`, the env steps in
  // batches trained on and in chunks waiting) and the progress line.
  void MaybeProgress(const proto::TrainingCounters& counters, const rl::EpisodeWindow& window,
                     int64_t seen_steps, int actors_alive);

  double steps_per_s() const { return steps_per_s_; }

 private:
  using Clock = std::chrono::steady_clock;

  const proto::RunConfig config_;
  const std::string run_dir_;
  UpdateHook on_update_;
  StatusHook on_status_;
  std::shared_ptr<spdlog::logger> log_;
  rl::MetricsFile metrics_;
  std::optional<rl::MetricsRow> last_row_;
  ServiceRow last_service_row_;
  std::string last_checkpoint_path_;
  int64_t last_checkpoint_version_ = -1;
  std::vector<int64_t> kept_checkpoints_;
  Clock::time_point start_ = Clock::now();
  Clock::time_point last_progress_ = Clock::now();
  Clock::time_point last_status_hook_;
  int64_t progress_steps_ = 0;
  double steps_per_s_ = 0;
};

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_LEARNER_REPORT_H_
