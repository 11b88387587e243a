// Prometheus metrics and health of the service's processes.
//
// LearnerMetrics: the learner's, fed by the learner's monitoring hooks
// (learner::LearnerOptions::on_update / on_status) and read at scrape time. Names and labels are
// listed in docs/deployment.md ("Monitoring"); deploy/monitoring/avdrl-dashboard.json charts them.
//
// Values that reset when the process restarts are counters (_total); those restored from a
// checkpoint (steps, version) are gauges. A value the learner has not produced yet (no update so
// far, a loss of the other phase) is left out rather than reported as 0.
// Thread safety: all methods may be called concurrently.
#ifndef AVDRL_COMMON_SERVICE_SERVICE_METRICS_H_
#define AVDRL_COMMON_SERVICE_SERVICE_METRICS_H_

#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "common/service/metrics_http.h"
#include "common/service/curve_server.h"
#include "prometheus/collectable.h"
#include "prometheus/metric_family.h"
#include "proto/wire.pb.h"

namespace avdrl::service {

class LearnerMetrics : public prometheus::Collectable {
 public:
  struct Options {
    // Liveness fails when the training thread has not reported a status for this long (an update
    // in progress does not report; keep it well above the longest update).
    std::chrono::milliseconds stall_after{std::chrono::minutes(10)};
    // The CURVE server's counts (null: CURVE is off).
    std::function<CurveServer::Counts()> auth;
  };

  explicit LearnerMetrics(Options options);

  // After each update: its metrics.csv row (column -> value, NaN where it does not apply).
  void OnUpdate(const std::map<std::string, double>& row);
  // A status snapshot from the training loop (what GetStatus answers, actors included).
  void OnStatus(const proto::Status& status);

  std::vector<prometheus::MetricFamily> Collect() const override;

  // Liveness: the training thread reported within stall_after (or has not started reporting yet).
  HealthCheck Health() const;
  // Readiness: the sockets are bound and the training loop runs (a first status arrived).
  HealthCheck Ready() const;

 private:
  using Clock = std::chrono::steady_clock;

  const Options options_;
  const Clock::time_point start_;

  mutable std::mutex mu_;
  // Guarded by mu_:
  std::map<std::string, double> row_;  // the last update's
  proto::Status status_;
  bool have_status_ = false;
  Clock::time_point last_status_;
  double last_update_unix_s_ = 0;
  int64_t updates_ = 0;   // in this process
  int64_t episodes_ = 0;  // finished episodes trained on, in this process
};

// The actor's metrics: read from the running actor at scrape time.
struct ActorSample {
  uint32_t actor_id = 0;       // 0 until registered
  int64_t env_steps = 0;
  int64_t chunks_sent = 0;
  int64_t registrations = 0;   // the first one, then one per reconnection
  int64_t policy_version = 0;  // of the weights it acts with
  int envs = 0;                // env copies asked for (--envs)
  int threads = 0;
};

class ActorMetrics : public prometheus::Collectable {
 public:
  // `sample` is called at every scrape (from the HTTP server's threads).
  explicit ActorMetrics(std::function<ActorSample()> sample);

  std::vector<prometheus::MetricFamily> Collect() const override;
  // Readiness: registered with a learner at least once.
  HealthCheck Ready() const;

 private:
  using Clock = std::chrono::steady_clock;
  const std::function<ActorSample()> sample_;
  mutable std::mutex mu_;
  // Guarded by mu_: the rate's window (at least kRateWindow long).
  mutable Clock::time_point window_start_;
  mutable int64_t window_steps_ = 0;
  mutable double steps_per_s_ = 0;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_SERVICE_METRICS_H_
