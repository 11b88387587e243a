#include "learner/learner_report.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/rl/run_start.h"
#include "learner/learner_server.h"
#include "learner/status_client.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;
// The least time between two on_status calls.
constexpr auto kStatusHookInterval = 100ms;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace

std::vector<double> ServiceRow::Values() const {
  std::vector<double> v = {lag_min, lag_mean, lag_max, actors_alive, envs_in_batch, wait_s,
                           batches_restarted};
  v.insert(v.end(), dropped.begin(), dropped.end());
  return v;
}

void ServiceRow::SetLags(const std::vector<int64_t>& lags) {
  if (lags.empty()) return;
  double sum = 0;
  for (int64_t l : lags) sum += static_cast<double>(l);
  lag_min = static_cast<double>(*std::min_element(lags.begin(), lags.end()));
  lag_max = static_cast<double>(*std::max_element(lags.begin(), lags.end()));
  lag_mean = sum / static_cast<double>(lags.size());
}

const std::vector<std::string>& ServiceColumns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c = {"lag_min", "lag_mean", "lag_max", "actors_alive",
                                  "envs_in_batch", "wait_s", "batches_restarted"};
    for (int r = 0; r < service::kNumRejects; ++r) {
      c.push_back(absl::StrCat("dropped_", service::RejectName(static_cast<service::Reject>(r))));
    }
    return c;
  }();
  return cols;
}

const std::vector<std::string>& LearnerMetricsColumns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c = rl::MetricsColumns();
    for (const std::string& s : ServiceColumns()) c.push_back(s);
    return c;
  }();
  return cols;
}

LearnerReporter::LearnerReporter(const proto::RunConfig& config, std::string run_dir,
                                 UpdateHook on_update, StatusHook on_status,
                                 std::shared_ptr<spdlog::logger> log)
    : config_(config),
      run_dir_(std::move(run_dir)),
      on_update_(std::move(on_update)),
      on_status_(std::move(on_status)),
      log_(std::move(log)) {}

absl::Status LearnerReporter::OpenMetrics(bool append) {
  return metrics_.Open(absl::StrCat(run_dir_, "/metrics.csv"), LearnerMetricsColumns(), append);
}

absl::Status LearnerReporter::OnUpdate(const rl::MetricsRow& row, const ServiceRow& service) {
  std::vector<double> values = row.Values();
  const std::vector<double> service_values = service.Values();
  values.insert(values.end(), service_values.begin(), service_values.end());
  last_row_ = row;
  last_service_row_ = service;
  if (absl::Status s = metrics_.Write(values); !s.ok()) return s;
  if (on_update_) {
    std::map<std::string, double> named;
    const std::vector<std::string>& cols = LearnerMetricsColumns();
    for (size_t i = 0; i < cols.size(); ++i) named[cols[i]] = values[i];
    on_update_(named);
  }
  return absl::OkStatus();
}

void LearnerReporter::OnCheckpoint(const std::string& path, int64_t version, std::vector<int64_t> kept) {
  last_checkpoint_path_ = path;
  last_checkpoint_version_ = version;
  kept_checkpoints_ = std::move(kept);
}

void LearnerReporter::UpdateStatus(LearnerState* state, const proto::TrainingCounters& counters, bool done) {
  std::unique_lock<std::mutex> lock(state->mu);
  proto::Status& s = state->status;
  s.set_phase(counters.phase());
  s.set_version(counters.policy_version());
  s.set_env_steps(counters.env_steps() + counters.imitation_env_steps());
  s.set_target_env_steps(config_.train().total_env_steps() + config_.train().imitation_env_steps());
  s.set_steps_per_s(steps_per_s_);
  s.set_last_checkpoint(last_checkpoint_path_);
  s.set_last_checkpoint_version(last_checkpoint_version_);
  s.mutable_checkpoint_versions()->Assign(kept_checkpoints_.begin(), kept_checkpoints_.end());
  s.set_uptime_s(Seconds(start_, Clock::now()));
  s.set_run_dir(run_dir_);
  s.set_done(done);
  // The training episodes of the last update (unset until one has finished).
  const double ret = last_row_.has_value() ? last_row_->ep_return_mean100 : ServiceRow::kNaN;
  const double crash = last_row_.has_value() ? last_row_->crash_rate100 : ServiceRow::kNaN;
  if (std::isfinite(ret)) {
    s.set_ep_return_mean100(ret);
  } else {
    s.clear_ep_return_mean100();
  }
  if (std::isfinite(crash)) {
    s.set_crash_rate100(crash);
  } else {
    s.clear_crash_rate100();
  }
  s.set_episodes(counters.episodes());
  const auto now = Clock::now();
  if (on_status_ && (now - last_status_hook_ >= kStatusHookInterval || done)) {
    last_status_hook_ = now;
    proto::Status snapshot;
    FillStatus(*state, now, &snapshot);
    lock.unlock();
    on_status_(snapshot);
  }
}

void LearnerReporter::MaybeProgress(const proto::TrainingCounters& counters,
                                    const rl::EpisodeWindow& window, int64_t seen_steps,
                                    int actors_alive) {
  const auto now = Clock::now();
  const double dt = Seconds(last_progress_, now);
  if (dt < config_.learner().progress_interval_s()) return;
  steps_per_s_ = static_cast<double>(seen_steps - progress_steps_) / dt;
  progress_steps_ = seen_steps;
  last_progress_ = now;
  const int64_t done = counters.env_steps() + counters.imitation_env_steps();
  const int64_t target = config_.train().total_env_steps() + config_.train().imitation_env_steps();
  const double eta = steps_per_s_ > 0 ? static_cast<double>(target - done) / steps_per_s_ : ServiceRow::kNaN;
  // The last update's losses, in avdrl-train's format (common/rl/trainer.cc): PPO's or the
  // imitation stage's, whichever the last update was; nothing before the first update.
  std::string losses;
  if (last_row_.has_value() && last_row_->phase == static_cast<double>(proto::PHASE_PPO)) {
    const rl::MetricsRow& r = *last_row_;
    losses = absl::StrFormat(" | pg %.4f vf %.4f ent %.3f kl %.4f clip %.3f ev %.3f", r.policy_loss,
                             r.value_loss, r.entropy, r.approx_kl, r.clip_fraction,
                             r.explained_variance);
  } else if (last_row_.has_value()) {
    losses = absl::StrFormat(" | action mse %.5f value mse %.5f", last_row_->action_mse,
                             last_row_->value_mse);
  }
  const ServiceRow& sr = last_service_row_;
  log_->info(
      "[{}] v{} | steps {}/{} ({:.1f}%) | {:.0f} steps/s | ETA {} | return100 {:.2f} crash {:.2f}{} | "
      "lag {}/{:.1f}/{} | actors {}",
      PhaseName(counters.phase()), counters.policy_version(), done, target,
      100.0 * done / std::max<int64_t>(target, 1), steps_per_s_,
      std::isnan(eta) ? std::string("-") : absl::StrFormat("%.0f s", eta), window.MeanReturn(),
      window.CrashRate(), losses, rl::FormatMetricValue(sr.lag_min), sr.lag_mean,
      rl::FormatMetricValue(sr.lag_max), actors_alive);
}

}  // namespace avdrl::learner
