#include "learner/learner.h"

#include <algorithm>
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
#include "common/rl/trainer.h"
#include "common/service/chunk_codec.h"
#include "common/service/endpoint.h"
#include "common/sim/params.h"
#include "common/util/proto_io.h"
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

// The columns the learner adds to avdrl-train's.
const std::vector<std::string>& ServiceColumns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c = {"lag_min", "lag_mean", "lag_max", "actors_alive",
                                  "envs_in_batch", "wait_s"};
    for (int r = 0; r < service::kNumRejects; ++r) {
      c.push_back(absl::StrCat("dropped_", service::RejectName(static_cast<service::Reject>(r))));
    }
    return c;
  }();
  return cols;
}

class Learner {
 public:
  Learner(const proto::RunConfig& config, const LearnerOptions& options, zmq::context_t* context,
          std::shared_ptr<spdlog::logger> log)
      : config_(config),
        options_(options),
        context_(context),
        log_(std::move(log)),
        store_(absl::StrCat(options.run_dir, "/", kCheckpointsDir),
               config.train().keep_checkpoints()),
        state_(config.train().num_envs(),
               std::chrono::milliseconds(static_cast<int64_t>(
                   config.learner().heartbeat_interval_s() * 1000 *
                   config.learner().heartbeat_liveness()))),
        sync_(config.learner().max_policy_lag() == 0),
        chunks_per_batch_(config.train().steps_per_env() / config.learner().chunk_steps()) {}

  absl::Status Start();
  absl::Status Run();
  void Shutdown();

 private:
  bool StopRequested() const { return options_.stop != nullptr && options_.stop->load(); }
  bool Done() const {
    return state_ppo() && train_state_.counters.env_steps() >= config_.train().total_env_steps();
  }
  bool state_ppo() const { return train_state_.counters.phase() == proto::PHASE_PPO; }
  void Publish(bool done);
  bool TryActivate();
  void HandleEvent(LearnerEvent& ev);
  bool BatchComplete() const;
  void Assemble();
  absl::Status Train();
  absl::Status WriteCheckpoint();
  void UpdateStatus();
  void MaybeProgress();
  absl::Status WriteMetrics(std::map<std::string, double> row);
  absl::StatusOr<proto::CheckpointReply> LoadCheckpoint(int64_t version) const;
  void CountDrop(service::Reject r) {
    std::lock_guard<std::mutex> lock(state_.mu);
    state_.CountReject(r);
  }

  const proto::RunConfig config_;
  const LearnerOptions options_;
  zmq::context_t* context_;
  std::shared_ptr<spdlog::logger> log_;
  rl::CheckpointStore store_;
  std::unique_ptr<rl::RunDirLock> run_lock_;  // held while the run writes its dir
  LearnerState state_;
  std::unique_ptr<LearnerServer> server_;
  const bool sync_;
  const int chunks_per_batch_;

  proto::ModelSpec spec_;
  std::optional<nn::PolicyNet<float>> net_;
  rl::TrainingState train_state_;
  std::optional<proto::ModelWeights> expert_;
  std::unique_ptr<rl::PpoUpdater> ppo_;
  std::unique_ptr<rl::ImitationUpdater> imitation_;

  // The batch being collected.
  int64_t batch_id_ = 0;
  bool batch_active_ = false;
  struct Share {
    int env_begin = 0, num_envs = 0;
    std::vector<std::optional<proto::TrajectoryChunk>> chunks;  // sync: by chunk_index
  };
  std::map<uint32_t, Share> shares_;             // sync: the active actors' contributions
  std::vector<proto::TrajectoryChunk> pool_;     // async: chunks in arrival order
  int64_t pool_steps_ = 0;
  rl::RolloutBatch batch_;
  std::vector<int64_t> batch_lags_;
  std::vector<proto::EpisodeSummary> episodes_;

  rl::EpisodeWindow window_;
  std::ofstream metrics_;
  Clock::time_point start_ = Clock::now();
  Clock::time_point batch_start_ = Clock::now();
  Clock::time_point last_progress_ = Clock::now();
  int64_t progress_steps_ = 0;
  double steps_per_s_ = 0;
  int64_t steps_accepted_ = 0;  // env steps in chunks taken into batches
  int64_t last_checkpoint_version_ = -1;
  std::vector<int64_t> kept_checkpoints_;  // store_.List() after the last save (or at start)
  std::string last_checkpoint_path_;
  std::map<std::string, double> last_row_;  // the last metrics row (for the progress line)
  Clock::time_point last_status_hook_;       // the last on_status call
};

absl::Status Learner::Start() {
  const proto::TrainConfig& train = config_.train();
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config_.model());
  if (!spec.ok()) return spec.status();
  spec_ = *spec;
  absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(spec_);
  if (!net.ok()) return net.status();
  net_.emplace(*net);
  if (absl::StatusOr<sim::SimParams> p = sim::SimParams::FromProto(config_.sim()); !p.ok()) {
    return p.status();
  }
  absl::StatusOr<rl::RunStart> start =
      rl::StartRun(config_, spec_, options_.run_dir, store_, options_.resume);
  if (!start.ok()) return start.status();
  kept_checkpoints_ = store_.List();
  run_lock_ = std::move(start->lock);
  train_state_ = std::move(start->state);
  expert_ = std::move(start->expert);
  if (start->resumed) {
    last_checkpoint_version_ = train_state_.counters.policy_version();
    last_checkpoint_path_ = store_.LatestPath();
  }
  // The actors own the action-noise streams: the checkpoint's copies are their initial states
  // (so that avdrl-train can resume a learner's run).
  ppo_ = std::make_unique<rl::PpoUpdater>(&*net_, rl::PpoOptions::FromProto(config_.ppo()));
  imitation_ = std::make_unique<rl::ImitationUpdater>(
      &*net_, rl::ImitationOptions::FromProto(config_.imitation()));

  {
    std::lock_guard<std::mutex> lock(state_.mu);
    state_.config = config_;
    if (expert_.has_value()) state_.expert = *expert_;
    state_.sync = sync_;
    state_.max_policy_lag = config_.learner().max_policy_lag();
    state_.run_dir = options_.run_dir;
  }
  Publish(false);

  ServerOptions so = ServerOptions::FromConfig(config_.learner());
  so.socket_setup = options_.socket_setup;
  so.load_checkpoint = [this](int64_t version) { return LoadCheckpoint(version); };
  server_ = std::make_unique<LearnerServer>(context_, &state_, so);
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
  if (start->resumed) {
    for (const std::string& note : start->notes) log_->warn("resume: {}", note);
    log_->info("resumed {} at policy version {} ({} PPO env steps, {} imitation env steps)",
               start->resumed_from, train_state_.counters.policy_version(), train_state_.counters.env_steps(),
               train_state_.counters.imitation_env_steps());
  }
  const std::string metrics_path = absl::StrCat(options_.run_dir, "/", kMetricsName);
  const bool append = options_.resume && std::filesystem::exists(metrics_path);
  metrics_.open(metrics_path, append ? std::ios::app : std::ios::trunc);
  if (!metrics_) return absl::InternalError(absl::StrCat("cannot open '", metrics_path, "'"));
  if (!append) metrics_ << absl::StrJoin(LearnerMetricsColumns(), ",") << "\n";
  if (options_.on_bound) {
    options_.on_bound(server_->trajectory_port(), server_->weights_port(), server_->control_port());
  }
  log_->info("model: {}, {} parameters; {} env slots x {} steps per update; {} mode{}",
             nn::DescribeArchitecture(spec_), net_->num_params(), train.num_envs(),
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
  w.set_version(train_state_.counters.policy_version());
  w.set_phase(train_state_.counters.phase());
  *w.mutable_policy()->mutable_spec() = spec_;
  w.mutable_policy()->mutable_parameters()->Assign(train_state_.params.begin(),
                                                   train_state_.params.end());
  w.set_batch_id(batch_id_);
  w.clear_active_actors();
  if (sync_) {
    for (const auto& [id, share] : shares_) w.add_active_actors(id);
    w.set_chunks_per_batch(chunks_per_batch_);
  } else {
    w.set_chunks_per_batch(0);
  }
  w.set_done(done);
  state_.active.clear();
  if (sync_) {
    for (const auto& [id, share] : shares_) state_.active.insert(id);
  }
  ++state_.publish_seq;
}

bool Learner::TryActivate() {
  // Synchronous mode: the next batch is collected by every actor alive now.
  std::map<uint32_t, Share> shares;
  int envs = 0;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    for (const auto& [id, a] : state_.registry.alive()) {
      Share s;
      s.env_begin = a.env_begin;
      s.num_envs = a.num_envs;
      s.chunks.resize(chunks_per_batch_);
      shares.emplace(id, std::move(s));
      envs += a.num_envs;
    }
  }
  const int min_envs =
      config_.learner().min_envs() > 0 ? config_.learner().min_envs() : config_.train().num_envs();
  // The first batch waits for min_envs env copies; later ones take whoever is there.
  const bool first = train_state_.counters.policy_version() == 0 && batch_id_ == 0;
  if (shares.empty() || (first && envs < min_envs)) return false;
  shares_ = std::move(shares);
  ++batch_id_;
  batch_active_ = true;
  batch_start_ = Clock::now();
  Publish(false);
  return true;
}

void Learner::HandleEvent(LearnerEvent& ev) {
  switch (ev.kind) {
    case LearnerEvent::kActorJoined:
      break;
    case LearnerEvent::kActorDead:
      if (sync_ && shares_.erase(ev.actor_id) > 0) {
        log_->warn("actor {} died: batch {} goes on without its env copies", ev.actor_id, batch_id_);
        std::lock_guard<std::mutex> lock(state_.mu);
        state_.active.erase(ev.actor_id);
      }
      if (sync_ && shares_.empty()) batch_active_ = false;  // re-activated with whoever is alive
      break;
    case LearnerEvent::kChunk: {
      proto::TrajectoryChunk& c = ev.chunk;
      if (sync_) {
        auto it = shares_.find(c.actor_id());
        if (!batch_active_ || c.batch_id() != batch_id_ || it == shares_.end()) {
          CountDrop(service::Reject::kStale);
          return;
        }
        if (c.chunk_index() < 0 || c.chunk_index() >= chunks_per_batch_ ||
            it->second.chunks[c.chunk_index()].has_value()) {
          CountDrop(c.chunk_index() < 0 || c.chunk_index() >= chunks_per_batch_
                        ? service::Reject::kShape
                        : service::Reject::kDuplicate);
          return;
        }
        it->second.chunks[c.chunk_index()] = std::move(c);
      } else {
        const int64_t lag = train_state_.counters.policy_version() - c.policy_version();
        if (lag > config_.learner().max_policy_lag() || c.phase() != train_state_.counters.phase()) {
          CountDrop(service::Reject::kStale);
          return;
        }
        pool_steps_ += static_cast<int64_t>(c.num_steps()) * c.num_envs();
        pool_.push_back(std::move(c));
      }
      break;
    }
  }
}

bool Learner::BatchComplete() const {
  if (!sync_) {
    return pool_steps_ >=
           static_cast<int64_t>(config_.train().num_envs()) * config_.train().steps_per_env();
  }
  if (!batch_active_ || shares_.empty()) return false;
  for (const auto& [id, s] : shares_) {
    for (const auto& c : s.chunks) {
      if (!c.has_value()) return false;
    }
  }
  return true;
}

void Learner::Assemble() {
  const bool imitation = train_state_.counters.phase() == proto::PHASE_IMITATION;
  const int64_t version = train_state_.counters.policy_version();
  batch_lags_.clear();
  episodes_.clear();
  if (sync_) {
    // Columns in env-index order, then steps: the layout avdrl-train's collector produces.
    std::vector<const Share*> order;
    for (const auto& [id, s] : shares_) order.push_back(&s);
    std::sort(order.begin(), order.end(),
              [](const Share* a, const Share* b) { return a->env_begin < b->env_begin; });
    int envs = 0;
    for (const Share* s : order) envs += s->num_envs;
    const int steps = config_.learner().chunk_steps();
    batch_.Resize(steps * chunks_per_batch_, envs, imitation);
    int col = 0;
    for (const Share* s : order) {
      for (int k = 0; k < chunks_per_batch_; ++k) {
        const proto::TrajectoryChunk& c = *s->chunks[k];
        service::PlaceChunk(c, k * steps, col, imitation, &batch_);
        batch_lags_.push_back(version - c.policy_version());
        for (const auto& ep : c.episodes()) episodes_.push_back(ep);
      }
      const proto::TrajectoryChunk& last = *s->chunks.back();
      for (int e = 0; e < s->num_envs; ++e) batch_.last_values[col + e] = last.last_values(e);
      col += s->num_envs;
    }
    shares_.clear();
    batch_active_ = false;
  } else {
    // The oldest chunks (arrival order) that make up one batch, ordered by (actor, sequence); the
    // rest waits for the next update.
    const int64_t target =
        static_cast<int64_t>(config_.train().num_envs()) * config_.train().steps_per_env();
    size_t take = 0;
    int64_t steps_taken = 0;
    while (take < pool_.size() && steps_taken < target) {
      steps_taken += static_cast<int64_t>(pool_[take].num_steps()) * pool_[take].num_envs();
      ++take;
    }
    std::vector<proto::TrajectoryChunk> used(std::make_move_iterator(pool_.begin()),
                                             std::make_move_iterator(pool_.begin() + take));
    pool_.erase(pool_.begin(), pool_.begin() + take);
    pool_steps_ -= steps_taken;
    std::sort(used.begin(), used.end(), [](const auto& a, const auto& b) {
      return a.actor_id() != b.actor_id() ? a.actor_id() < b.actor_id() : a.sequence() < b.sequence();
    });
    // Each chunk's env copies are columns of their own (GAE runs within a column).
    const int steps = config_.learner().chunk_steps();
    int envs = 0;
    for (const auto& c : used) envs += c.num_envs();
    batch_.Resize(steps, envs, imitation);
    int col = 0;
    for (const auto& c : used) {
      service::PlaceChunk(c, 0, col, imitation, &batch_);
      for (int e = 0; e < c.num_envs(); ++e) batch_.last_values[col + e] = c.last_values(e);
      col += c.num_envs();
      batch_lags_.push_back(version - c.policy_version());
      for (const auto& ep : c.episodes()) episodes_.push_back(ep);
    }
  }
}

absl::Status Learner::Train() {
  const auto t0 = Clock::now();
  const double wait_s = Seconds(batch_start_, t0);
  Assemble();
  if (absl::Status s = rl::ValidateRolloutBatch(
          batch_, train_state_.counters.phase() == proto::PHASE_IMITATION);
      !s.ok()) {
    return absl::InternalError(absl::StrCat("assembled an invalid batch: ", s.message()));
  }
  std::map<std::string, double> row;
  const proto::TrainConfig& train = config_.train();
  steps_accepted_ += batch_.size();
  if (train_state_.counters.phase() == proto::PHASE_IMITATION) {
    const rl::ImitationStats st = rl::UpdateWithObsNormalizer(
        train_state_.obs_normalizer ? &*train_state_.obs_normalizer : nullptr, spec_, &batch_,
        &train_state_.params, [&] {
          return imitation_->Update(batch_, &train_state_.params, &train_state_.adam,
                                    &train_state_.learner_rng);
        });
    if (st.skipped_steps > 0) {
      log_->warn("update of version {}: {} minibatch step(s) skipped: non-finite loss or gradient (a poisoned batch?)",
                 train_state_.counters.policy_version(), st.skipped_steps);
    }
    train_state_.counters.set_imitation_env_steps(train_state_.counters.imitation_env_steps() +
                                                  batch_.size());
    train_state_.counters.set_imitation_updates(train_state_.counters.imitation_updates() + 1);
    row["learning_rate"] = st.learning_rate;
    row["imitation_loss"] = st.loss;
    row["action_mse"] = st.action_mse;
    row["value_mse"] = st.value_mse;
    row["grad_norm"] = st.grad_norm;
  } else {
    train_state_.counters.set_env_steps(train_state_.counters.env_steps() + batch_.size());
    const double lr = rl::PpoLearningRate(ppo_->options(), train_state_.counters.env_steps(),
                                          train.total_env_steps());
    const rl::PpoStats st = rl::UpdateWithObsNormalizer(
        train_state_.obs_normalizer ? &*train_state_.obs_normalizer : nullptr, spec_, &batch_,
        &train_state_.params, [&] {
          return ppo_->Update(batch_, lr, &train_state_.params, &train_state_.adam,
                              &train_state_.learner_rng);
        });
    if (st.skipped_steps > 0) {
      log_->warn("update of version {}: {} minibatch step(s) skipped: non-finite loss or gradient (a poisoned batch?)",
                 train_state_.counters.policy_version(), st.skipped_steps);
    }
    train_state_.counters.set_updates(train_state_.counters.updates() + 1);
    row["learning_rate"] = st.learning_rate;
    row["policy_loss"] = st.policy_loss;
    row["value_loss"] = st.value_loss;
    row["entropy"] = st.entropy;
    row["approx_kl"] = st.approx_kl;
    row["clip_fraction"] = st.clip_fraction;
    row["explained_variance"] = st.explained_variance;
    row["grad_norm"] = st.grad_norm;
    row["first_ratio_deviation"] = st.first_minibatch_max_abs_ratio_deviation;
    row["early_stopped"] = st.early_stopped ? 1 : 0;
    if (sync_ && st.first_minibatch_max_abs_ratio_deviation >
                     (train_state_.obs_normalizer ? rl::ObsNormalizer::kRatioTolerance : 0.0)) {
      log_->warn("first minibatch ratio deviates from 1 by {} (the batch is not on-policy)",
                 st.first_minibatch_max_abs_ratio_deviation);
    }
  }
  const auto t1 = Clock::now();
  train_state_.counters.set_policy_version(train_state_.counters.policy_version() + 1);
  train_state_.counters.set_episodes(train_state_.counters.episodes() +
                                     static_cast<int64_t>(episodes_.size()));
  double ret = 0, len = 0;
  for (const auto& ep : episodes_) {
    window_.Add(service::ToEpisodeStats(ep));
    ret += ep.episode_return();
    len += ep.length();
  }
  if (train_state_.counters.phase() == proto::PHASE_IMITATION &&
      train_state_.counters.imitation_env_steps() >= train.imitation_env_steps()) {
    // As avdrl-train: PPO starts from the imitated weights with a fresh optimiser.
    train_state_.counters.set_phase(proto::PHASE_PPO);
    train_state_.adam = nn::Adam(net_->num_params(), rl::PpoOptions::FromProto(config_.ppo()).adam);
    log_->info("imitation done after {} env steps; PPO starts (actors switch to the student)",
               train_state_.counters.imitation_env_steps());
    window_ = rl::EpisodeWindow();
  }
  // The metrics row.
  row["policy_version"] = static_cast<double>(train_state_.counters.policy_version());
  row["phase"] = static_cast<double>(train_state_.counters.phase());
  row["env_steps"] = static_cast<double>(train_state_.counters.env_steps());
  row["imitation_env_steps"] = static_cast<double>(train_state_.counters.imitation_env_steps());
  row["wall_s"] = Seconds(start_, t1);
  row["collect_s"] = wait_s;
  row["update_s"] = Seconds(t0, t1);
  row["steps_per_s"] = static_cast<double>(batch_.size()) / std::max(1e-9, wait_s + Seconds(t0, t1));
  const float* log_std = train_state_.params.data() + net_->log_std_offset();
  row["log_std_mean"] = 0.5 * (log_std[0] + log_std[1]);
  row["episodes"] = static_cast<double>(episodes_.size());
  if (!episodes_.empty()) {
    row["ep_return_mean"] = ret / static_cast<double>(episodes_.size());
    row["ep_length_mean"] = len / static_cast<double>(episodes_.size());
  }
  row["ep_return_mean100"] = window_.MeanReturn();
  row["ep_length_mean100"] = window_.MeanLength();
  row["crash_rate100"] = window_.CrashRate();
  row["offroad_rate100"] = window_.OffroadRate();
  row["speed_mean100_mps"] = window_.MeanSpeedMps();
  row["distance_mean100_m"] = window_.MeanDistanceM();
  if (!batch_lags_.empty()) {
    double sum = 0;
    for (int64_t l : batch_lags_) sum += static_cast<double>(l);
    row["lag_min"] = static_cast<double>(*std::min_element(batch_lags_.begin(), batch_lags_.end()));
    row["lag_max"] = static_cast<double>(*std::max_element(batch_lags_.begin(), batch_lags_.end()));
    row["lag_mean"] = sum / static_cast<double>(batch_lags_.size());
  }
  row["envs_in_batch"] = batch_.num_envs;
  row["wait_s"] = wait_s;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    row["actors_alive"] = state_.registry.alive_count();
    for (int r = 0; r < service::kNumRejects; ++r) {
      row[absl::StrCat("dropped_", service::RejectName(static_cast<service::Reject>(r)))] =
          static_cast<double>(state_.rejected[r]);
    }
  }
  last_row_ = row;
  if (absl::Status s = WriteMetrics(row); !s.ok()) return s;
  if (options_.on_update) options_.on_update(row);
  const int every = train.checkpoint_every_updates();
  if (every > 0 && train_state_.counters.policy_version() % every == 0) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  batch_start_ = Clock::now();
  return absl::OkStatus();
}

absl::Status Learner::WriteMetrics(std::map<std::string, double> row) {
  std::vector<std::string> cells;
  for (const std::string& col : LearnerMetricsColumns()) {
    auto it = row.find(col);
    cells.push_back(rl::FormatMetricValue(it == row.end() ? kNaN : it->second));
  }
  metrics_ << absl::StrJoin(cells, ",") << "\n";
  metrics_.flush();
  if (!metrics_) return absl::InternalError("writing metrics.csv failed");
  return absl::OkStatus();
}

absl::Status Learner::WriteCheckpoint() {
  const int64_t version = train_state_.counters.policy_version();
  const proto::Checkpoint ckpt = rl::MakeCheckpoint(config_, spec_, train_state_,
                                                    expert_.has_value() ? &*expert_ : nullptr);
  if (absl::Status s = store_.Save(ckpt, version); !s.ok()) return s;
  last_checkpoint_version_ = version;
  last_checkpoint_path_ = store_.NumberedPath(version);
  kept_checkpoints_ = store_.List();
  log_->info("checkpoint {}", last_checkpoint_path_);
  return absl::OkStatus();
}

void Learner::UpdateStatus() {
  std::unique_lock<std::mutex> lock(state_.mu);
  proto::Status& s = state_.status;
  s.set_phase(train_state_.counters.phase());
  s.set_version(train_state_.counters.policy_version());
  s.set_env_steps(train_state_.counters.env_steps() + train_state_.counters.imitation_env_steps());
  s.set_target_env_steps(config_.train().total_env_steps() + config_.train().imitation_env_steps());
  s.set_steps_per_s(steps_per_s_);
  s.set_last_checkpoint(last_checkpoint_path_);
  s.set_last_checkpoint_version(last_checkpoint_version_);
  s.mutable_checkpoint_versions()->Assign(kept_checkpoints_.begin(), kept_checkpoints_.end());
  s.set_uptime_s(Seconds(start_, Clock::now()));
  s.set_run_dir(options_.run_dir);
  s.set_done(Done());
  // The training episodes of the last update (unset until one has finished).
  auto row_value = [&](const char* k) {
    auto it = last_row_.find(k);
    return it == last_row_.end() ? kNaN : it->second;
  };
  if (const double r = row_value("ep_return_mean100"); std::isfinite(r)) {
    s.set_ep_return_mean100(r);
  } else {
    s.clear_ep_return_mean100();
  }
  if (const double c = row_value("crash_rate100"); std::isfinite(c)) {
    s.set_crash_rate100(c);
  } else {
    s.clear_crash_rate100();
  }
  s.set_episodes(train_state_.counters.episodes());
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
  int64_t pending = pool_steps_;
  for (const auto& [id, s] : shares_) {
    for (const auto& c : s.chunks) {
      if (c.has_value()) pending += static_cast<int64_t>(c->num_steps()) * c->num_envs();
    }
  }
  const int64_t seen = steps_accepted_ + pending;
  steps_per_s_ = static_cast<double>(seen - progress_steps_) / dt;
  progress_steps_ = seen;
  last_progress_ = now;
  const int64_t done = train_state_.counters.env_steps() + train_state_.counters.imitation_env_steps();
  const int64_t target = config_.train().total_env_steps() + config_.train().imitation_env_steps();
  const double eta = steps_per_s_ > 0 ? static_cast<double>(target - done) / steps_per_s_ : kNaN;
  int alive;
  {
    std::lock_guard<std::mutex> lock(state_.mu);
    alive = state_.registry.alive_count();
  }
  auto get = [&](const char* k) {
    auto it = last_row_.find(k);
    return it == last_row_.end() ? kNaN : it->second;
  };
  // The last update's losses, in avdrl-train's format (common/rl/trainer.cc): PPO's or the
  // imitation stage's, whichever the last update was; nothing before the first update.
  std::string losses;
  if (last_row_.count("policy_loss") > 0) {
    losses = absl::StrFormat(" | pg %.4f vf %.4f ent %.3f kl %.4f clip %.3f ev %.3f",
                             get("policy_loss"), get("value_loss"), get("entropy"), get("approx_kl"),
                             get("clip_fraction"), get("explained_variance"));
  } else if (last_row_.count("imitation_loss") > 0) {
    losses = absl::StrFormat(" | action mse %.5f value mse %.5f", get("action_mse"), get("value_mse"));
  }
  log_->info(
      "[{}] v{} | steps {}/{} ({:.1f}%) | {:.0f} steps/s | ETA {} | return100 {:.2f} crash {:.2f}{} | "
      "lag {}/{:.1f}/{} | actors {}",
      PhaseName(train_state_.counters.phase()), train_state_.counters.policy_version(), done, target,
      100.0 * done / std::max<int64_t>(target, 1), steps_per_s_,
      std::isnan(eta) ? std::string("-") : absl::StrFormat("%.0f s", eta), window_.MeanReturn(),
      window_.CrashRate(), losses, rl::FormatMetricValue(get("lag_min")), get("lag_mean"),
      rl::FormatMetricValue(get("lag_max")), alive);
}

absl::Status Learner::Run() {
  if (sync_) TryActivate();
  std::vector<LearnerEvent> events;
  while (!Done() && !StopRequested()) {
    events.clear();
    {
      std::unique_lock<std::mutex> lock(state_.mu);
      state_.events_cv.wait_for(lock, kEventWait, [&] { return !state_.events.empty(); });
      // Asynchronous mode holds at most one batch of chunks here; the rest stays queued, so
      // the network thread's bounded queue (and the sockets behind it) push back on the actors.
      const int64_t target =
          static_cast<int64_t>(config_.train().num_envs()) * config_.train().steps_per_env();
      int64_t pooled = pool_steps_;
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
    if (sync_ && !batch_active_) TryActivate();
    if (BatchComplete()) {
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
  if (train_state_.counters.policy_version() != last_checkpoint_version_) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  UpdateStatus();
  log_->info("{} after {} PPO env steps, {} imitation env steps, {} episodes, {:.1f} s",
             StopRequested() ? "stopped" : "done", train_state_.counters.env_steps(),
             train_state_.counters.imitation_env_steps(), train_state_.counters.episodes(),
             Seconds(start_, Clock::now()));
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
        range("learner.health_stall_s", l.health_stall_s(), 1, kMaxSeconds)}) {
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
                        zmq::context_t* context, const std::shared_ptr<spdlog::logger>& log) {
  Learner learner(config, options, context, log);
  absl::Status s = learner.Start();
  if (s.ok()) s = learner.Run();
  learner.Shutdown();
  return s;
}

}  // namespace avdrl::learner
