#include "learner/learner.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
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
#include "learner/learner_report.h"
#include "learner/learner_server.h"
#include "learner/learner_state.h"
#include "learner/status_client.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;
constexpr char kMetricsName[] = "metrics.csv";
constexpr char kCheckpointsDir[] = "checkpoints";
// How long the training thread waits for events before looking at the clock again.
constexpr auto kEventWait = 50ms;
// After training, how long the final "done" broadcast is given to reach the actors.
constexpr auto kDoneGrace = 300ms;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// GetCheckpoint's answer: the store's checkpoint of `version` (< 0: the latest). NotFound names
// the versions kept.
absl::StatusOr<proto::CheckpointReply> LoadCheckpoint(const rl::CheckpointStore& store, int64_t version) {
  const std::string path = version < 0 ? store.LatestPath() : store.NumberedPath(version);
  absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(path);
  if (!ckpt.ok()) {
    if (version >= 0 && ckpt.status().code() == absl::StatusCode::kNotFound) {
      std::vector<std::string> kept;
      for (int64_t v : store.List()) kept.push_back(std::to_string(v));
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

// The learner's start-up lines: the model, the batch layout, the mode and the addresses bound.
void LogListening(const proto::RunConfig& config, const rl::TrainingCore& core,
                  const LearnerServer& server, spdlog::logger& log) {
  const proto::LearnerConfig& l = config.learner();
  const bool sync = l.max_policy_lag() == 0;
  log.info("model: {}, {} parameters; {} env slots x {} steps per update; {} mode{}",
           nn::DescribeArchitecture(core.spec()), core.net().num_params(), config.train().num_envs(),
           config.train().steps_per_env(), sync ? "synchronous" : "asynchronous",
           sync ? "" : absl::StrCat(" (max policy lag ", l.max_policy_lag(), ")"));
  log.info("listening: trajectories {} (port {}), weights {} (port {}), control {} (port {}){}",
           l.trajectory_bind(), server.trajectory_port(), l.weights_bind(), server.weights_port(),
           l.control_bind(), server.control_port(),
           l.control_local_bind().empty()
               ? std::string()
               : absl::StrCat(", local control ", l.control_local_bind(), " (no CURVE)"));
}

// Publishes a version: the weights, phase and batch the network thread sends (GetWeights, PUB), and
// in synchronous mode the actors collecting the batch.
void PublishVersion(const proto::TrainingCounters& counters, const proto::ModelSpec& spec,
                    const std::vector<float>& params, int64_t batch_id, const SyncAssembler* sync,
                    bool done, LearnerState* state) {
  std::lock_guard<std::mutex> lock(state->mu);
  proto::PolicyWeights& w = state->weights;
  w.set_protocol(service::kProtocolVersion);
  w.set_version(counters.policy_version());
  w.set_phase(counters.phase());
  *w.mutable_policy()->mutable_spec() = spec;
  w.mutable_policy()->mutable_parameters()->Assign(params.begin(), params.end());
  w.set_batch_id(batch_id);
  w.clear_active_actors();
  state->active.clear();
  if (sync != nullptr) {
    for (uint32_t id : sync->actors()) {
      w.add_active_actors(id);
      state->active.insert(id);
    }
    w.set_chunks_per_batch(sync->chunks_per_batch());
  } else {
    w.set_chunks_per_batch(0);
  }
  w.set_done(done);
  ++state->publish_seq;
}

// Calls LearnerOptions::on_run_dir_ready (which may throw spdlog's exception).
absl::Status RunDirReady(const LearnerOptions& options) {
  if (!options.on_run_dir_ready) return absl::OkStatus();
  try {
    options.on_run_dir_ready();
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("cannot open the log in '", options.run_dir, "': ", e.what()));
  }
  return absl::OkStatus();
}

// How long an actor may stay silent before it is counted dead.
std::chrono::milliseconds ActorTimeout(const proto::LearnerConfig& l) {
  return std::chrono::milliseconds(
      static_cast<int64_t>(l.heartbeat_interval_s() * 1000 * l.heartbeat_liveness()));
}

// The batch assembly of the mode the config asks for.
std::unique_ptr<BatchAssembler> MakeAssembler(const proto::RunConfig& config) {
  const int steps = config.learner().chunk_steps();
  if (config.learner().max_policy_lag() == 0) {
    return std::make_unique<SyncAssembler>(steps, config.train().steps_per_env() / steps);
  }
  return std::make_unique<LaggedAssembler>(
      steps, static_cast<int64_t>(config.train().num_envs()) * config.train().steps_per_env());
}

// The service's columns of an update's metrics row.
ServiceRow MakeServiceRow(const AssembledBatch& batch, double wait_s, int64_t batches_restarted,
                          LearnerState* state) {
  ServiceRow row;
  row.SetLags(batch.lags);
  row.envs_in_batch = batch.batch.num_envs;
  row.wait_s = wait_s;
  row.batches_restarted = static_cast<double>(batches_restarted);
  std::lock_guard<std::mutex> lock(state->mu);
  row.actors_alive = state->registry.alive_count();
  for (int r = 0; r < service::kNumRejects; ++r) row.dropped[r] = static_cast<double>(state->rejected[r]);
  return row;
}

// Moves the events waiting for the training thread into *out (waiting at most kEventWait for
// one). Asynchronous mode takes chunks only until `pooled` (steps already held) reaches `target`:
// the rest stays queued, so the network thread's bounded queue (and the transport behind it)
// pushes back on the actors.
void TakeEvents(LearnerState* state, bool sync, int64_t pooled, int64_t target,
                std::vector<LearnerEvent>* out) {
  out->clear();
  std::unique_lock<std::mutex> lock(state->mu);
  state->events_cv.wait_for(lock, kEventWait, [&] { return !state->events.empty(); });
  while (!state->events.empty()) {
    LearnerEvent& next = state->events.front();
    if (!sync && next.kind == LearnerEvent::kChunk) {
      if (pooled >= target) break;
      pooled += static_cast<int64_t>(next.chunk.num_steps()) * next.chunk.num_envs();
    }
    out->push_back(std::move(next));
    state->events.pop_front();
  }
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
        state_(config.train().num_envs(), ActorTimeout(config.learner())),
        sync_(config.learner().max_policy_lag() == 0),
        assembler_(MakeAssembler(config)),
        sync_assembler_(dynamic_cast<SyncAssembler*>(assembler_.get())),
        reporter_(config, options.run_dir, options.on_update, options.on_status, log_) {}

  absl::Status Start();
  absl::Status Run();
  void Shutdown();

 private:
  bool StopRequested() const { return options_.stop != nullptr && options_.stop->load(); }
  bool Done() const { return core_->Done(); }
  const proto::TrainingCounters& counters() const { return core_->counters(); }
  void Publish(bool done);
  bool TryActivate();
  // Sync: begins the batch again when it has received no chunk for learner.batch_timeout_s.
  void MaybeRestartBatch();
  void HandleEvent(LearnerEvent& ev);
  absl::Status Train();
  absl::Status WriteCheckpoint();
  void Report();  // status and progress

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
  LearnerReporter reporter_;

  Clock::time_point start_ = Clock::now();
  Clock::time_point batch_start_ = Clock::now();
  Clock::time_point last_chunk_ = Clock::now();  // sync: the batch's last accepted chunk (or start)
  int64_t batches_restarted_ = 0;
  int64_t steps_accepted_ = 0;  // env steps in chunks taken into batches
};

absl::Status Learner::Start() {
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config_.model());
  if (!spec.ok()) return spec.status();
  if (absl::StatusOr<sim::SimParams> p = sim::SimParams::FromProto(config_.sim()); !p.ok()) {
    return p.status();
  }
  absl::StatusOr<rl::RunStart> start =
      rl::StartRun(config_, *spec, options_.run_dir, store_, options_.resume);
  if (!start.ok()) return start.status();
  run_lock_ = std::move(start->lock);
  // The actors own the action-noise streams: the checkpoint's copies are their initial states
  // (so that avdrl-train can resume a learner's run).
  absl::StatusOr<std::unique_ptr<rl::TrainingCore>> core = rl::TrainingCore::Create(
      config_, std::move(start->state), std::move(start->expert), &store_, log_);
  if (!core.ok()) return core.status();
  core_ = *std::move(core);
  if (start->resumed) {
    core_->MarkCheckpointed();
    reporter_.OnCheckpoint(store_.LatestPath(), core_->last_checkpoint_version(), store_.List());
  } else {
    reporter_.OnCheckpoint("", -1, store_.List());
  }

  state_.Configure(config_, core_->expert(), options_.run_dir);
  Publish(false);

  ServerOptions so = ServerOptions::FromConfig(config_.learner());
  so.load_checkpoint = [this](int64_t version) { return LoadCheckpoint(store_, version); };
  server_ = std::make_unique<LearnerServer>(std::move(transport_), &state_, so);
  // The first status reply already names the run (launchers check the run dir of the learner
  // answering on their ports).
  reporter_.UpdateStatus(&state_, counters(), Done());
  if (absl::Status s = server_->Start(); !s.ok()) return s;
  // Nothing in the run dir is written before the lock and the binds succeed: a learner that
  // cannot bind (another one holds the ports) leaves a live run's files alone.
  if (absl::Status s = RunDirReady(options_); !s.ok()) return s;
  if (absl::Status s = rl::CommitRunStart(config_, options_.run_dir, store_, &*start); !s.ok()) return s;
  if (start->resumed) rl::LogResume(*start, counters(), *log_);
  const bool append =
      options_.resume && std::filesystem::exists(absl::StrCat(options_.run_dir, "/", kMetricsName));
  if (absl::Status s = reporter_.OpenMetrics(append); !s.ok()) return s;
  if (options_.on_bound) {
    options_.on_bound(server_->trajectory_port(), server_->weights_port(), server_->control_port());
  }
  LogListening(config_, *core_, *server_, *log_);
  return absl::OkStatus();
}

void Learner::Publish(bool done) {
  PublishVersion(core_->counters(), core_->spec(), core_->state().params, batch_id_, sync_assembler_, done,
                 &state_);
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

void Learner::MaybeRestartBatch() {
  if (!sync_assembler_->active() || assembler_->Complete() ||
      Seconds(last_chunk_, Clock::now()) <= config_.learner().batch_timeout_s()) {
    return;
  }
  const int64_t stalled = batch_id_;
  if (!TryActivate()) return;
  ++batches_restarted_;
  log_->warn("batch {} received no chunk for {:.1f} s (a chunk lost or rejected): begun again as batch {} "
             "of version {}; the run differs from avdrl-train's from here",
             stalled, config_.learner().batch_timeout_s(), batch_id_, counters().policy_version());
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
        state_.CountRejectLocked(*r);
      } else {
        last_chunk_ = Clock::now();
      }
      break;
    }
  }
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
  const ServiceRow service = MakeServiceRow(assembled_, wait_s, batches_restarted_, &state_);
  if (absl::Status s = reporter_.OnUpdate(step.row, service); !s.ok()) return s;
  if (core_->CheckpointDue()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  batch_start_ = Clock::now();
  return absl::OkStatus();
}

absl::Status Learner::WriteCheckpoint() {
  if (absl::Status s = core_->SaveCheckpoint(); !s.ok()) return s;
  const std::string path = store_.NumberedPath(core_->last_checkpoint_version());
  reporter_.OnCheckpoint(path, core_->last_checkpoint_version(), store_.List());
  log_->info("checkpoint {}", path);
  return absl::OkStatus();
}

void Learner::Report() {
  reporter_.UpdateStatus(&state_, counters(), Done());
  reporter_.MaybeProgress(counters(), core_->window(), steps_accepted_ + assembler_->PendingSteps(),
                          state_.AliveCount());
}

absl::Status Learner::Run() {
  if (sync_) TryActivate();
  std::vector<LearnerEvent> events;
  const int64_t target =
      static_cast<int64_t>(config_.train().num_envs()) * config_.train().steps_per_env();
  while (!Done() && !StopRequested()) {
    TakeEvents(&state_, sync_, assembler_->PendingSteps(), target, &events);
    for (LearnerEvent& ev : events) HandleEvent(ev);
    if (sync_ && !sync_assembler_->active()) TryActivate();
    if (sync_) MaybeRestartBatch();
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
    Report();
  }
  if (core_->HasUnsavedUpdates()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  reporter_.UpdateStatus(&state_, counters(), Done());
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
