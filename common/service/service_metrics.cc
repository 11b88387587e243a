#include "common/service/service_metrics.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace avdrl::service {
namespace {

using prometheus::ClientMetric;
using prometheus::MetricFamily;
using prometheus::MetricType;
using Labels = std::vector<ClientMetric::Label>;

// The window over which an actor's steps/s is measured (scrapes closer together reuse the value).
constexpr std::chrono::seconds kRateWindow{1};

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// Builds families one sample at a time; a family with no sample is not emitted.
class Families {
 public:
  void Add(const std::string& name, const std::string& help, MetricType type, double value,
           Labels labels = {}) {
    if (std::isnan(value)) return;
    MetricFamily* f = nullptr;
    for (MetricFamily& g : out_) {
      if (g.name == name) f = &g;
    }
    if (f == nullptr) {
      out_.push_back(MetricFamily{name, help, type, {}});
      f = &out_.back();
    }
    ClientMetric m;
    m.label = std::move(labels);
    if (type == MetricType::Counter) {
      m.counter.value = value;
    } else {
      m.gauge.value = value;
    }
    f->metric.push_back(std::move(m));
  }
  void Gauge(const std::string& name, const std::string& help, double value, Labels labels = {}) {
    Add(name, help, MetricType::Gauge, value, std::move(labels));
  }
  void Counter(const std::string& name, const std::string& help, double value, Labels labels = {}) {
    Add(name, help, MetricType::Counter, value, std::move(labels));
  }
  std::vector<MetricFamily> Take() { return std::move(out_); }

 private:
  std::vector<MetricFamily> out_;
};

double Get(const std::map<std::string, double>& row, const std::string& key) {
  auto it = row.find(key);
  return it == row.end() ? std::nan("") : it->second;
}

}  // namespace

LearnerMetrics::LearnerMetrics(Options options) : options_(std::move(options)), start_(Clock::now()) {}

void LearnerMetrics::OnUpdate(const std::map<std::string, double>& row) {
  std::lock_guard<std::mutex> lock(mu_);
  row_ = row;
  ++updates_;
  const double episodes = Get(row, "episodes");
  if (!std::isnan(episodes)) episodes_ += static_cast<int64_t>(episodes);
  last_update_unix_s_ = UnixNow();
}

void LearnerMetrics::OnStatus(const proto::Status& status) {
  std::lock_guard<std::mutex> lock(mu_);
  status_ = status;
  have_status_ = true;
  last_status_ = Clock::now();
}

std::vector<MetricFamily> LearnerMetrics::Collect() const {
  Families f;
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = Clock::now();
  f.Gauge("avdrl_learner_uptime_seconds", "Seconds since this learner process started.",
          std::chrono::duration<double>(now - start_).count());
  f.Gauge("avdrl_learner_curve_enabled", "1 when CURVE encryption and the client allow-list are on.",
          options_.auth ? 1 : 0);
  if (options_.auth) {
    const CurveServer::Counts c = options_.auth();
    const std::string help = "CURVE handshakes by result: accepted, refused_key (not on the allow-list), "
                             "refused_other (another mechanism), failed_handshake (no or wrong keys).";
    f.Counter("avdrl_learner_auth_total", help, static_cast<double>(c.accepted), {{"result", "accepted"}});
    f.Counter("avdrl_learner_auth_total", help, static_cast<double>(c.refused_key), {{"result", "refused_key"}});
    f.Counter("avdrl_learner_auth_total", help, static_cast<double>(c.refused_other),
              {{"result", "refused_other"}});
    f.Counter("avdrl_learner_auth_total", help, static_cast<double>(c.failed_handshakes),
              {{"result", "failed_handshake"}});
  }
  if (have_status_) {
    const proto::Status& s = status_;
    f.Gauge("avdrl_learner_status_age_seconds",
            "Seconds since the training loop last reported (grows during an update).",
            std::chrono::duration<double>(now - last_status_).count());
    const std::string phase_help = "The training phase (1 for the current one).";
    f.Gauge("avdrl_learner_phase", phase_help, s.phase() == proto::PHASE_IMITATION ? 1 : 0,
            {{"phase", "imitation"}});
    f.Gauge("avdrl_learner_phase", phase_help, s.phase() == proto::PHASE_PPO ? 1 : 0, {{"phase", "ppo"}});
    f.Gauge("avdrl_learner_policy_version", "The current policy version (one per update).",
            static_cast<double>(s.version()));
    f.Gauge("avdrl_learner_env_steps", "Environment steps trained on (imitation plus PPO), restored on resume.",
            static_cast<double>(s.env_steps()));
    f.Gauge("avdrl_learner_env_steps_target", "Environment steps the run trains for (imitation plus PPO).",
            static_cast<double>(s.target_env_steps()));
    f.Gauge("avdrl_learner_steps_per_second", "Environment steps per second arriving from the actors.",
            s.steps_per_s());
    f.Gauge("avdrl_learner_actors_alive", "Actors whose heartbeats arrive.", s.actors_alive());
    f.Gauge("avdrl_learner_env_slots", "The run's env slots (train.num_envs).", s.total_envs());
    f.Gauge("avdrl_learner_env_slots_free", "Env slots not assigned to an alive actor.", s.free_envs());
    f.Gauge("avdrl_learner_last_checkpoint_version", "Policy version of the newest checkpoint (-1: none).",
            static_cast<double>(s.last_checkpoint_version()));
    f.Gauge("avdrl_learner_done", "1 once training reached its target.", s.done() ? 1 : 0);
    for (const auto& [reason, count] : s.rejected()) {
      f.Counter("avdrl_learner_rejected_messages_total",
                "Chunks and control messages rejected since start, by reason.", static_cast<double>(count),
                {{"reason", reason}});
    }
    for (const proto::ActorStatus& a : s.actors()) {
      const Labels l = {{"actor", std::to_string(a.actor_id())}, {"host", a.hostname()}};
      f.Gauge("avdrl_learner_actor_envs", "Env copies assigned to an alive actor.", a.num_envs(), l);
      f.Gauge("avdrl_learner_actor_env_steps", "Env steps an alive actor reports.",
              static_cast<double>(a.env_steps()), l);
      f.Gauge("avdrl_learner_actor_steps_per_second", "Env steps per second an alive actor reports.",
              a.steps_per_s(), l);
      f.Gauge("avdrl_learner_actor_policy_version", "Policy version an alive actor acts with.",
              static_cast<double>(a.version()), l);
      f.Gauge("avdrl_learner_actor_heartbeat_age_seconds", "Seconds since an alive actor's last heartbeat.",
              a.last_heartbeat_age_s(), l);
    }
  }
  f.Counter("avdrl_learner_updates_total", "Updates (imitation or PPO) done by this process.",
            static_cast<double>(updates_));
  if (updates_ > 0) {
    const auto& r = row_;
    f.Gauge("avdrl_learner_last_update_timestamp_seconds",
            "Unix time of the last update (alert when it stops moving).", last_update_unix_s_);
    f.Counter("avdrl_learner_episodes_total", "Finished episodes trained on by this process.",
              static_cast<double>(episodes_));
    const std::string lag_help = "Policy lag of the last batch's chunks, in versions.";
    f.Gauge("avdrl_learner_policy_lag", lag_help, Get(r, "lag_min"), {{"stat", "min"}});
    f.Gauge("avdrl_learner_policy_lag", lag_help, Get(r, "lag_mean"), {{"stat", "mean"}});
    f.Gauge("avdrl_learner_policy_lag", lag_help, Get(r, "lag_max"), {{"stat", "max"}});
    const std::string loss_help = "Losses of the last update (PPO: policy, value; imitation: imitation, "
                                  "action_mse, value_mse).";
    for (const char* k : {"policy", "value", "imitation"}) {
      f.Gauge("avdrl_learner_loss", loss_help, Get(r, absl::StrCat(k, "_loss")), {{"kind", k}});
    }
    f.Gauge("avdrl_learner_loss", loss_help, Get(r, "action_mse"), {{"kind", "action_mse"}});
    f.Gauge("avdrl_learner_loss", loss_help, Get(r, "value_mse"), {{"kind", "value_mse"}});
    f.Gauge("avdrl_learner_approx_kl", "Approximate KL divergence of the last PPO update.", Get(r, "approx_kl"));
    f.Gauge("avdrl_learner_entropy", "Policy entropy in the last PPO update.", Get(r, "entropy"));
    f.Gauge("avdrl_learner_clip_fraction", "Fraction of ratios clipped in the last PPO update.",
            Get(r, "clip_fraction"));
    f.Gauge("avdrl_learner_explained_variance", "Explained variance of the value function (last PPO update).",
            Get(r, "explained_variance"));
    f.Gauge("avdrl_learner_learning_rate", "Learning rate of the last update.", Get(r, "learning_rate"));
    f.Gauge("avdrl_learner_grad_norm", "Gradient norm of the last update (before clipping).", Get(r, "grad_norm"));
    f.Gauge("avdrl_learner_log_std_mean", "Mean log standard deviation of the policy.", Get(r, "log_std_mean"));
    const std::string ret_help = "Mean episode return: of the last batch's episodes, or of the last 100.";
    f.Gauge("avdrl_learner_episode_return", ret_help, Get(r, "ep_return_mean"), {{"window", "batch"}});
    f.Gauge("avdrl_learner_episode_return", ret_help, Get(r, "ep_return_mean100"), {{"window", "100"}});
    const std::string len_help = "Mean episode length in policy steps (last batch / last 100 episodes).";
    f.Gauge("avdrl_learner_episode_length", len_help, Get(r, "ep_length_mean"), {{"window", "batch"}});
    f.Gauge("avdrl_learner_episode_length", len_help, Get(r, "ep_length_mean100"), {{"window", "100"}});
    f.Gauge("avdrl_learner_crash_rate", "Fraction of the last 100 episodes that ended in a crash.",
            Get(r, "crash_rate100"), {{"window", "100"}});
    f.Gauge("avdrl_learner_offroad_rate", "Fraction of the last 100 episodes that ended off the road.",
            Get(r, "offroad_rate100"), {{"window", "100"}});
    f.Gauge("avdrl_learner_episode_speed_mps", "Mean speed over the last 100 episodes, m/s.",
            Get(r, "speed_mean100_mps"), {{"window", "100"}});
    f.Gauge("avdrl_learner_update_seconds", "Duration of the last update.", Get(r, "update_s"));
    f.Gauge("avdrl_learner_collect_seconds", "Time the last batch took to arrive.", Get(r, "collect_s"));
    f.Gauge("avdrl_learner_batch_envs", "Env copies in the last batch.", Get(r, "envs_in_batch"));
  }
  return f.Take();
}

HealthCheck LearnerMetrics::Health() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!have_status_) return {};  // still starting (reading checkpoints, binding)
  const auto age = Clock::now() - last_status_;
  if (age > options_.stall_after) {
    return {false, absl::StrFormat("the training loop has not reported for %.0f s (limit %.0f s)",
                                   std::chrono::duration<double>(age).count(),
                                   std::chrono::duration<double>(options_.stall_after).count())};
  }
  return {};
}

HealthCheck LearnerMetrics::Ready() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (!have_status_) return {false, "starting: the sockets are not serving yet"};
  return {};
}

ActorMetrics::ActorMetrics(std::function<ActorSample()> sample)
    : sample_(std::move(sample)), window_start_(Clock::now()) {}

std::vector<MetricFamily> ActorMetrics::Collect() const {
  const ActorSample s = sample_();
  Families f;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - window_start_).count();
    if (dt >= std::chrono::duration<double>(kRateWindow).count()) {
      steps_per_s_ = static_cast<double>(s.env_steps - window_steps_) / dt;
      window_start_ = now;
      window_steps_ = s.env_steps;
    }
    f.Gauge("avdrl_actor_steps_per_second", "Env steps per second (over the time since an earlier scrape).",
            steps_per_s_);
  }
  f.Counter("avdrl_actor_env_steps_total", "Env steps collected.", static_cast<double>(s.env_steps));
  f.Counter("avdrl_actor_chunks_sent_total", "Trajectory chunks handed to the trajectory socket.",
            static_cast<double>(s.chunks_sent));
  f.Counter("avdrl_actor_registrations_total", "Registrations with a learner (the first, then reconnections).",
            static_cast<double>(s.registrations));
  f.Counter("avdrl_actor_reconnects_total", "Registrations after the first (the learner went away or dropped us).",
            static_cast<double>(std::max<int64_t>(0, s.registrations - 1)));
  f.Gauge("avdrl_actor_policy_version", "Policy version of the weights the actor acts with.",
          static_cast<double>(s.policy_version));
  f.Gauge("avdrl_actor_envs", "Env copies the actor runs (as asked with --envs).", s.envs);
  f.Gauge("avdrl_actor_threads", "Threads stepping the env copies.", s.threads);
  f.Gauge("avdrl_actor_id", "The id the learner gave this actor (0: not registered yet).", s.actor_id);
  return f.Take();
}

HealthCheck ActorMetrics::Ready() const {
  if (sample_().registrations == 0) return {false, "not registered with a learner yet"};
  return {};
}

}  // namespace avdrl::service
