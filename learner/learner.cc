#include "learner/learner.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/rl/imitation.h"
#include "common/rl/ppo.h"
#include "common/rl/rollout.h"
#include "common/rl/run_start.h"
#include "common/rl/seeds.h"
#include "common/rl/training_core.h"
#include "common/service/chunk_codec.h"
#include "common/service/endpoint.h"
#include "common/sim/params.h"
#include "common/util/proto_io.h"
#include "learner/batch_assembler.h"
#include "learner/learner_server.h"
#include "learner/learner_state.h"
#include "learner/status_client.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr char kMetricsName[] = "metrics.csv";
constexpr char kCheckpointsDir[] = "checkpoints";
// How long the training thread waits for events before looking at the clock again.
constexpr auto kEventWait = 50ms;
// After training, how long the final "done" broadcast is given to reach the actors.
constexpr auto kDoneGrace = 300ms;
// The least time between two LearnerOptions::on_status calls.
constexpr auto kStatusHookInterval = 100ms;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// The columns the learner adds to avdrl-train's, typed: the policy lag of the batch's chunks, the
// actors, the env copies in the batch, the seconds waited for it, the synchronous batches begun
// again so far (learner.batch_timeout_s), and the rejected messages by reason (service::Reject
// order).
struct ServiceRow {
  double lag_min = kNaN, lag_mean = kNaN, lag_max = kNaN, actors_alive = kNaN,
         envs_in_batch = kNaN, wait_s = kNaN, batches_restarted = kNaN;
  std::array<double, service::kNumRejects> dropped{};

  std::vector<double> Values() const {
    std::vector<double> v = {lag_min, lag_mean, lag_max, actors_alive, envs_in_batch, wait_s,
                             batches_restarted};
    v.insert(v.end(), dropped.begin(), dropped.end());
    return v;
  }
};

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

class Learner {
 public:
  Learner(const proto::RunConfig& config, const LearnerOptions& options,
          std::unique_ptr<service::LearnerTransport> transport, std::shared_ptr<spdlog::logger> log)
      : config_(config),
        options_(options),
        transport_(std::move(transport)),
        log_(std::move(log)),
        store_(absl::StrCat(options.run_dir, "/", kCheckpointsDir),
               config.train().keep_checkpoints()),
        state_(config.train().num_envs(),
               std::chrono::milliseconds(static_cast<int64_t>(
                   config.learner().heartbeat_interval_s() * 1000 *
                   config.learner().heartbeat_liveness()))),
        sync_(config.learner().max_policy_lag() == 0) {
    const int steps = config.learner().chunk_steps();
    if (sync_) {
      auto sync = std::make_unique<SyncAssembler>(steps, config.train().steps_per_env() / steps);
      sync_assembler_ = sync.get();
      assembler_ = std::move(sync);
    } else {
      assembler_ = std::make_unique<LaggedAssembler>(
          steps, static_cast<int64_t>(config.train().num_envs()) * config.train().steps_per_env());
    }
  }

  absl::Status Start();
  absl::Status Run();
  void Shutdown();

 private:
  bool StopRequested() const { return options_.stop != nullptr && options_.stop->load(); }
  bool Done() const { return core_->Done(); }
  const proto::TrainingCounters& counters() const { return core_->counters(); }
  void Publish(bool done);
  bool TryActivate();
  void HandleEvent(LearnerEvent& ev);
  absl::Status Train();
  ServiceRow MakeServiceRow(double wait_s);
  absl::Status WriteCheckpoint();
  void UpdateStatus();
  void MaybeProgress();
  absl::StatusOr<proto::CheckpointReply> LoadCheckpoint(int64_t version) const;
  void CountDrop(service::Reject r) {
    std::lock_guard<std::mutex> lock(state_.mu);
    state_.CountReject(r);
  }

  const proto::RunConfig config_;
  const LearnerOptions options_;
  std::unique_ptr<service::LearnerTransport> transport_;  // until the server takes it
  std::shared_ptr<spdlog::logger> log_;
  rl::CheckpointStore store_;
  std::unique_ptr<rl::RunDirLock> run_lock_;  // held while the run writes its dir
  LearnerState state_;
  std::unique_ptr<LearnerServer> server_;
  const bool sync_;
  std::unique_ptr<rl::TrainingCore> core_;
  std::unique_ptr<BatchAssembler> assembler_;
  SyncAssembler* sync_assembler_ = nullptr;  // assembler_ in synchronous mode
  int64_t batch_id_ = 0;                      // sync: the batch being (or last) collected
  AssembledBatch assembled_;
  rl::MetricsFile metrics_;

  Clock::time_point start_ = Clock::now();
  Clock::time_point batch_start_ = Clock::now();
  Clock::time_point last_chunk_ = Clock::now();  // sync: the batch's last accepted chunk (or start)
  int64_t batches_restarted_ = 0;
  Clock::time_point last_progress_ = Clock::now();
  int64_t progress_steps_ = 0;
  double steps_per_s_ = 0;
  int64_t steps_accepted_ = 0;  // env steps in chunks taken into batches
  std::vector<int64_t> kept_checkpoints_;  // store_.List() after the last save (or at start)
  std::string last_checkpoint_path_;
  std::optional<rl::MetricsRow> last_row_;  // the last update's (for the progress line and status)
  ServiceRow last_service_row_;
  Clock::time_point last_status_hook_;      // the last on_status call
};

absl::Status Learner::Start() {
  const proto::TrainConfig& train = config_.train();
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config_.model());
  if (!spec.ok()) return spec.status();
  if (absl::StatusOr<sim::SimParams> p = sim::SimParams::FromProto(config_.sim()); !p.ok()) {
    return p.status();
  }
  absl::StatusOr<rl::RunStart> start =
      rl::StartRun(config_, *spec, options_.run_dir, store_, options_.resume);
  if (!start.ok()) return start.status();
  kept_checkpoints_ = store_.List();
  run_lock_ = std::move(start->lock);
  // The actors own the action-noise streams: the checkpoint's copies are their initial states
  // (so that avdrl-train can resume a learner's run).
  absl::StatusOr<std::unique_ptr<rl::TrainingCore>> core = rl::TrainingCore::Create(
      config_, std::move(start->state), std::move(start->expert), &store_, log_);
  if (!core.ok()) return core.status();
  core_ = *std::move(core);
  if (start->resumed) {
    core_->MarkCheckpointed();
    last_checkpoint_path_ = store_.LatestPath();
  }

  {
    std::lock_guard<std::mutex> lock(state_.mu);
    state_.config = config_;
    if (core_->expert().has_value()) state_.expert = *core_->expert();
    state_.sync = sync_;
    state_.max_policy_lag = config_.learner().max_policy_lag();
    state_.run_dir = options_.run_dir;
  }
  Publish(false);

  ServerOptions so = ServerOptions::FromConfig(config_.learner());
  so.load_checkpoint = [this](int64_t version) { return LoadCheckpoint(version); };
  server_ = std::make_unique<LearnerServer>(std::move(transport_), &state_, so);
  // The first status reply already names the run (launchers check the run dir of the learner
  // answering on their ports).
  UpdateStatus();
  if (absl::Status s = server_->Start(); !s.ok()) return s;
  // Nothing in the run dir is written before the lock and the binds succeed: a learner that
  // cannot bind (another one holds the ports) leaves a live run's files alone.
  if (options_.on_run_dir_ready) {
    try {
      options_.on_run_dir_ready();
    } catch (const std::exception& e) {
      return absl::InternalError(absl::StrCat("cannot open the log in '", options_.run_dir, "': ", e.what()));
    }
  }
  if (absl::Status s = rl::CommitRunStart(config_, options_.run_dir, store_, &*start); !s.ok()) return s;
  if (start->resumed) rl::LogResume(*start, counters(), *log_);
  const std::string metrics_path = absl::StrCat(options_.run_dir, "/", kMetricsName);
  const bool append = options_.resume && std::filesystem::exists(metrics_path);
  if (absl::Status s = metrics_.Open(metrics_path, LearnerMetricsColumns(), append); !s.ok()) return s;
  if (options_.on_bound) {
    options_.on_bound(server_->trajectory_port(), server_->weights_port(), server_->control_port());
  }
  log_->info("model: {}, {} parameters; {} env slots x {} steps per update; {} mode{}",
             nn::DescribeArchitecture(core_->spec()), core_->net().num_params(), train.num_envs(),
             train.steps_per_env(), sync_ ? "synchronous" : "asynchronous",
             sync_ ? "" : absl::StrCat(" (max policy lag ", config_.learner().max_policy_lag(), ")"));
  log_->info("listening: trajectories {} (port {}), weights {} (port {}), control {} (port {}){}",
             config_.learner().trajectory_bind(), server_->trajectory_port(),
             config_.learner().weights_bind(), server_->weights_port(),
             config_.learner().control_bind(), server_->control_port(),
             config_.learner().control_local_bind().empty()
                 ? std::string()
                 : absl::StrCat(", local control ", config_.learner().control_local_bind(),
                                " (no CURVE)"));
  return absl::OkStatus();
}

absl::StatusOr<proto::CheckpointReply> Learner::LoadCheckpoint(int64_t version) const {
  const std::string path = version < 0 ? store_.LatestPath() : store_.NumberedPath(version);
  absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(path);
  if (!ckpt.ok()) {
    if (version >= 0 && ckpt.status().code() == absl::StatusCode::kNotFound) {
      std::vector<std::string> kept;
      for (int64_t v : store_.List()) kept.push_back(std::to_string(v));
      return absl::NotFoundError(absl::StrCat("no checkpoint of version ", version,
                                              " (kept: ", absl::StrJoin(kept, ", "), ")"));
    }
    return ckpt.status();
  }
  proto::CheckpointReply reply;
  reply.set_path(path);
  *reply.mutable_checkpoint() = std::move(*ckpt);
  return reply;
}

void Learner::Publish(bool done) {
  std::lock_guard<std::mutex> lock(state_.mu);
  proto::PolicyWeights& w = state_.weights;
  w.set_protocol(service::kProtocolVersion);
  w.set_version(counters().policy_version());
  w.set_phase(counters().phase());
  *w.mutable_policy()->mutable_spec() = core_->spec();
  w.mutable_policy()->mutable_parameters()->Assign(core_->state().params.begin(),
                                                   core_->state().params.end());
  w.set_batch_id(batch_id_);
  w.clear_active_actors();
  state_.active.clear();
  if (sync_) {
    for (uint32_t id : sync_assembler_->actors()) {
      w.add_active_actors(id);
      state_.active.insert(id);
    }
    w.set_chunks_per_batch(sync_assembler_->chunks_per_batch());
  } else {
    w.set_chunks_per_batch(0);
  }
  w.set_done(done);
  ++state_.publish_seq;
}

bool Learner::TryActivate() {
  // Synchronous mode: the next batch is collected by every actor alive now.
  std::map<uint32_t, ActorInfo> alive;
  int envs = 0;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    alive = state_.registry.alive();
  }
  for (const auto& [id, a] : alive) envs += a.num_envs;
  const int min_envs =
      config_.learner().min_envs() > 0 ? config_.learner().min_envs() : config_.train().num_envs();
  // The first batch waits for min_envs env copies; later ones take whoever is there.
  const bool first = counters().policy_version() == 0 && batch_id_ == 0;
  if (alive.empty() || (first && envs < min_envs)) return false;
  sync_assembler_->Begin(++batch_id_, alive);
  batch_start_ = last_chunk_ = Clock::now();
  Publish(false);
  return true;
}

void Learner::HandleEvent(LearnerEvent& ev) {
  switch (ev.kind) {
    case LearnerEvent::kActorJoined:
      break;
    case LearnerEvent::kActorDead:
      if (assembler_->ActorDied(ev.actor_id)) {
        log_->warn("actor {} died: batch {} goes on without its env copies", ev.actor_id, batch_id_);
        std::lock_guard<std::mutex> lock(state_.mu);
        state_.active.erase(ev.actor_id);
      }
      break;
    case LearnerEvent::kChunk: {
      CollectionState now;
      now.version = counters().policy_version();
      now.phase = counters().phase();
      now.sync = sync_;
      now.max_policy_lag = config_.learner().max_policy_lag();
      if (std::optional<service::Reject> r = assembler_->Add(std::move(ev.chunk), now); r.has_value()) {
        CountDrop(*r);
      } else {
        last_chunk_ = Clock::now();
      }
      break;
    }
  }
}

ServiceRow Learner::MakeServiceRow(double wait_s) {
  ServiceRow row;
  const std::vector<int64_t>& lags = assembled_.lags;
  if (!lags.empty()) {
    double sum = 0;
    for (int64_t l : lags) sum += static_cast<double>(l);
    row.lag_min = static_cast<double>(*std::min_element(lags.begin(), lags.end()));
    row.lag_max = static_cast<double>(*std::max_element(lags.begin(), lags.end()));
    row.lag_mean = sum / static_cast<double>(lags.size());
  }
  row.envs_in_batch = assembled_.batch.num_envs;
  row.wait_s = wait_s;
  row.batches_restarted = static_cast<double>(batches_restarted_);
  std::lock_guard<std::mutex> lock(state_.mu);
  row.actors_alive = state_.registry.alive_count();
  for (int r = 0; r < service::kNumRejects; ++r) row.dropped[r] = static_cast<double>(state_.rejected[r]);
  return row;
}

absl::Status Learner::Train() {
  const auto t0 = Clock::now();
  const double wait_s = Seconds(batch_start_, t0);
  assembler_->Assemble(core_->imitating(), counters().policy_version(), &assembled_);
  if (absl::Status s = rl::ValidateRolloutBatch(assembled_.batch, core_->imitating()); !s.ok()) {
    return absl::InternalError(absl::StrCat("assembled an invalid batch: ", s.message()));
  }
  steps_accepted_ += assembled_.batch.size();
  std::vector<sim::EpisodeStats> episodes;
  episodes.reserve(assembled_.episodes.size());
  for (const proto::EpisodeSummary& ep : assembled_.episodes) episodes.push_back(service::ToEpisodeStats(ep));
  rl::TrainStepResult step = core_->TrainStep(&assembled_.batch, episodes, /*expect_on_policy=*/sync_);
  const auto t1 = Clock::now();
  if (step.imitation_done) {
    log_->info("imitation done after {} env steps; PPO starts (actors switch to the student)",
               counters().imitation_env_steps());
  }
  step.row.SetTiming(wait_s, Seconds(t0, t1), Seconds(start_, t1), assembled_.batch.size());
  std::vector<double> values = step.row.Values();
  last_row_ = step.row;
  last_service_row_ = MakeServiceRow(wait_s);
  const std::vector<double> service_values = last_service_row_.Values();
  values.insert(values.end(), service_values.begin(), service_values.end());
  if (absl::Status s = metrics_.Write(values); !s.ok()) return s;
  if (options_.on_update) {
    std::map<std::string, double> named;
    const std::vector<std::string>& cols = LearnerMetricsColumns();
    for (size_t i = 0; i < cols.size(); ++i) named[cols[i]] = values[i];
    options_.on_update(named);
  }
  if (core_->CheckpointDue()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  batch_start_ = Clock::now();
  return absl::OkStatus();
}

absl::Status Learner::WriteCheckpoint() {
  if (absl::Status s = core_->SaveCheckpoint(); !s.ok()) return s;
  last_checkpoint_path_ = store_.NumberedPath(core_->last_checkpoint_version());
  kept_checkpoints_ = store_.List();
  log_->info("checkpoint {}", last_checkpoint_path_);
  return absl::OkStatus();
}

void Learner::UpdateStatus() {
  std::unique_lock<std::mutex> lock(state_.mu);
  proto::Status& s = state_.status;
  s.set_phase(counters().phase());
  s.set_version(counters().policy_version());
  s.set_env_steps(counters().env_steps() + counters().imitation_env_steps());
  s.set_target_env_steps(config_.train().total_env_steps() + config_.train().imitation_env_steps());
  s.set_steps_per_s(steps_per_s_);
  s.set_last_checkpoint(last_checkpoint_path_);
  s.set_last_checkpoint_version(core_->last_checkpoint_version());
  s.mutable_checkpoint_versions()->Assign(kept_checkpoints_.begin(), kept_checkpoints_.end());
  s.set_uptime_s(Seconds(start_, Clock::now()));
  s.set_run_dir(options_.run_dir);
  s.set_done(Done());
  // The training episodes of the last update (unset until one has finished).
  const double ret = last_row_.has_value() ? last_row_->ep_return_mean100 : kNaN;
  const double crash = last_row_.has_value() ? last_row_->crash_rate100 : kNaN;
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
  s.set_episodes(counters().episodes());
  const auto now = Clock::now();
  if (options_.on_status && (now - last_status_hook_ >= kStatusHookInterval || Done())) {
    last_status_hook_ = now;
    proto::Status snapshot;
    FillStatus(state_, now, &snapshot);
    lock.unlock();
    options_.on_status(snapshot);
  }
}

void Learner::MaybeProgress() {
  const auto now = Clock::now();
  const double dt = Seconds(last_progress_, now);
  if (dt < config_.learner().progress_interval_s()) return;
  // Steps in batches trained on, plus the chunks waiting, per second.
  const int64_t seen = steps_accepted_ + assembler_->PendingSteps();
  steps_per_s_ = static_cast<double>(seen - progress_steps_) / dt;
  progress_steps_ = seen;
  last_progress_ = now;
  const int64_t done = counters().env_steps() + counters().imitation_env_steps();
  const int64_t target = config_.train().total_env_steps() + config_.train().imitation_env_steps();
  const double eta = steps_per_s_ > 0 ? static_cast<double>(target - done) / steps_per_s_ : kNaN;
  int alive;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    alive = state_.registry.alive_count();
  }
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
      PhaseName(counters().phase()), counters().policy_version(), done, target,
      100.0 * done / std::max<int64_t>(target, 1), steps_per_s_,
      std::isnan(eta) ? std::string("-") : absl::StrFormat("%.0f s", eta),
      core_->window().MeanReturn(), core_->window().CrashRate(), losses,
      rl::FormatMetricValue(sr.lag_min), sr.lag_mean, rl::FormatMetricValue(sr.lag_max), alive);
}

absl::Status Learner::Run() {
  if (sync_) TryActivate();
  std::vector<LearnerEvent> events;
  const int64_t target =
      static_cast<int64_t>(config_.train().num_envs()) * config_.train().steps_per_env();
  while (!Done() && !StopRequested()) {
    events.clear();
    {
      std::unique_lock<std::mutex> lock(state_.mu);
      state_.events_cv.wait_for(lock, kEventWait, [&] { return !state_.events.empty(); });
      // Asynchronous mode holds at most one batch of chunks here; the rest stays queued, so
      // the network thread's bounded queue (and the sockets behind it) push back on the actors.
      int64_t pooled = assembler_->PendingSteps();
      while (!state_.events.empty()) {
        LearnerEvent& next = state_.events.front();
        if (!sync_ && next.kind == LearnerEvent::kChunk) {
          if (pooled >= target) break;
          pooled += static_cast<int64_t>(next.chunk.num_steps()) * next.chunk.num_envs();
        }
        events.push_back(std::move(next));
        state_.events.pop_front();
      }
    }
    for (LearnerEvent& ev : events) HandleEvent(ev);
    if (sync_ && !sync_assembler_->active()) TryActivate();
    if (sync_ && sync_assembler_->active() && !assembler_->Complete() &&
        Seconds(last_chunk_, Clock::now()) > config_.learner().batch_timeout_s()) {
      const int64_t stalled = batch_id_;
      if (TryActivate()) {
        ++batches_restarted_;
        log_->warn("batch {} received no chunk for {:.1f} s (a chunk lost or rejected): begun again as "
                   "batch {} of version {}; the run differs from avdrl-train's from here",
                   stalled, config_.learner().batch_timeout_s(), batch_id_, counters().policy_version());
      }
    }
    if (assembler_->Complete()) {
      if (absl::Status s = Train(); !s.ok()) return s;
      if (Done()) break;
      if (sync_) {
        if (!TryActivate()) Publish(false);  // nobody alive: publish the version anyway
      } else {
        Publish(false);
      }
    }
    if (options_.checkpoint_now != nullptr && options_.checkpoint_now->exchange(false)) {
      log_->info("checkpoint requested (signal)");
      if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
    }
    UpdateStatus();
    MaybeProgress();
  }
  if (core_->HasUnsavedUpdates()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  UpdateStatus();
  rl::LogEnd(StopRequested(), counters(), Seconds(start_, Clock::now()), *log_);
  if (Done()) {
    Publish(true);  // tells the actors to exit
    std::this_thread::sleep_for(kDoneGrace);
  }
  return absl::OkStatus();
}

void Learner::Shutdown() {
  if (server_) server_->Stop();
}

}  // namespace

const std::vector<std::string>& LearnerMetricsColumns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c = rl::MetricsColumns();
    for (const std::string& s : ServiceColumns()) c.push_back(s);
    return c;
  }();
  return cols;
}

absl::Status ValidateServiceConfig(const proto::RunConfig& config) {
  const proto::LearnerConfig& l = config.learner();
  const proto::TrainConfig& t = config.train();
  auto bad = [](const std::string& field, const std::string& why) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is invalid: ", why));
  };
  // lo <= v <= hi (NaN and infinities fail): a value outside is an error naming the field, never an
  // overflow further on (a buffer size in bytes, a timeout in ms).
  auto range = [&](const std::string& field, double v, double lo, double hi) -> absl::Status {
    if (v >= lo && v <= hi) return absl::OkStatus();
    return bad(field, absl::StrFormat("must be in [%.10g, %.10g], got %.10g", lo, hi, v));
  };
  constexpr double kMaxBufferKb = 1 << 20;  // 1 GiB; the kernel caps it lower anyway
  constexpr double kMaxSeconds = 86400;
  if (l.max_policy_lag() < 0) return bad("learner.max_policy_lag", "must be >= 0");
  if (l.chunk_steps() < 1) return bad("learner.chunk_steps", "must be >= 1");
  if (t.steps_per_env() % l.chunk_steps() != 0) {
    return bad("learner.chunk_steps", absl::StrCat(l.chunk_steps(), " must divide train.steps_per_env (",
                                                   t.steps_per_env(), ")"));
  }
  if (l.min_envs() < 0 || l.min_envs() > t.num_envs()) {
    return bad("learner.min_envs", absl::StrCat(l.min_envs(), " must be in [0, train.num_envs = ",
                                                t.num_envs(), "]"));
  }
  for (const absl::Status& s :
       {range("learner.max_policy_lag", l.max_policy_lag(), 0, 1000000),
        range("learner.chunk_steps", l.chunk_steps(), 1, 1 << 20),
        range("learner.heartbeat_interval_s", l.heartbeat_interval_s(), 0.01, 3600),
        range("learner.heartbeat_liveness", l.heartbeat_liveness(), 1, 1000),
        range("learner.max_message_mb", l.max_message_mb(), 1, 4096),
        range("learner.receive_hwm", l.receive_hwm(), 1, 1000000),
        range("learner.receive_buffer_kb", l.receive_buffer_kb(), 4, kMaxBufferKb),
        range("learner.chunk_queue", l.chunk_queue(), 1, 100000),
        range("learner.linger_s", l.linger_s(), 0, 3600),
        range("learner.progress_interval_s", l.progress_interval_s(), 0.1, kMaxSeconds),
        range("learner.health_stall_s", l.health_stall_s(), 1, kMaxSeconds),
        range("learner.batch_timeout_s", l.batch_timeout_s(), 0.01, kMaxSeconds)}) {
    if (!s.ok()) return s;
  }
  if (!l.control_local_bind().empty()) {
    absl::StatusOr<service::Endpoint> ep = service::ParseEndpoint(l.control_local_bind(), true);
    if (!ep.ok()) return bad("learner.control_local_bind", std::string(ep.status().message()));
    if (!ep->IsLoopback()) {
      return bad("learner.control_local_bind",
                 absl::StrCat(l.control_local_bind(), " is not a loopback address (it is never encrypted)"));
    }
  }
  const proto::ActorConfig& a = config.actor();
  for (const absl::Status& s : {range("actor.send_hwm", a.send_hwm(), 1, 1000000),
                                range("actor.send_buffer_kb", a.send_buffer_kb(), 4, kMaxBufferKb),
                                range("actor.request_timeout_s", a.request_timeout_s(), 0.01, 3600),
                                range("actor.reconnect_max_s", a.reconnect_max_s(), 0.01, 3600),
                                range("actor.inference_batch", a.inference_batch(), 0, 1 << 20)}) {
    if (!s.ok()) return s;
  }
  // A chunk must fit the learner's message limit (about 170 bytes per env step, plus slack).
  const int64_t chunk_bytes = int64_t{l.chunk_steps()} * t.num_envs() * 200;
  if (chunk_bytes > (int64_t{l.max_message_mb()} << 20)) {
    return bad("learner.max_message_mb", absl::StrCat("a chunk of ", l.chunk_steps(), " steps x ",
                                                      t.num_envs(), " envs needs about ",
                                                      chunk_bytes >> 20, " MiB"));
  }
  return absl::OkStatus();
}

absl::Status RunLearner(const proto::RunConfig& config, const LearnerOptions& options,
                        std::unique_ptr<service::LearnerTransport> transport,
                        const std::shared_ptr<spdlog::logger>& log) {
  Learner learner(config, options, std::move(transport), log);
  absl::Status s = learner.Start();
  if (s.ok()) s = learner.Run();
  learner.Shutdown();
  return s;
}

}  // namespace avdrl::learner
