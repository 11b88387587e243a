#include "common/rl/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/rl/collector.h"
#include "common/rl/imitation.h"
#include "common/rl/parallel_collector.h"
#include "common/rl/ppo.h"
#include "common/rl/run_start.h"
#include "common/rl/seeds.h"
#include "common/rl/vector_env.h"
#include "common/sim/params.h"
#include "common/util/proto_io.h"

namespace avdrl::rl {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr char kMetricsName[] = "metrics.csv";
constexpr char kCheckpointsDir[] = "checkpoints";

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// One metrics.csv row, in MetricsColumns() order.
struct MetricsRow {
  double policy_version = kNaN, phase = kNaN, env_steps = kNaN, imitation_env_steps = kNaN,
         wall_s = kNaN, steps_per_s = kNaN, collect_s = kNaN, update_s = kNaN,
         learning_rate = kNaN, policy_loss = kNaN, value_loss = kNaN, entropy = kNaN,
         approx_kl = kNaN, clip_fraction = kNaN, explained_variance = kNaN, grad_norm = kNaN,
         first_ratio_deviation = kNaN, early_stopped = kNaN, imitation_loss = kNaN,
         action_mse = kNaN, value_mse = kNaN, episodes = kNaN, ep_return_mean = kNaN,
         ep_length_mean = kNaN, ep_return_mean100 = kNaN, ep_length_mean100 = kNaN,
         crash_rate100 = kNaN, offroad_rate100 = kNaN, speed_mean100_mps = kNaN,
         distance_mean100_m = kNaN, log_std_mean = kNaN;

  std::vector<double> Values() const {
    return {policy_version, phase, env_steps, imitation_env_steps, wall_s, steps_per_s,
            collect_s, update_s, learning_rate, policy_loss, value_loss, entropy, approx_kl,
            clip_fraction, explained_variance, grad_norm, first_ratio_deviation, early_stopped,
            imitation_loss, action_mse, value_mse, episodes, ep_return_mean, ep_length_mean,
            ep_return_mean100, ep_length_mean100, crash_rate100, offroad_rate100,
            speed_mean100_mps, distance_mean100_m, log_std_mean};
  }
};

// Everything one training process holds. Built by Start, driven by Run.
class Training {
 public:
  Training(const proto::RunConfig& config, const TrainerOptions& options,
           std::shared_ptr<spdlog::logger> log)
      : config_(config), options_(options), log_(std::move(log)),
        store_(absl::StrCat(options.run_dir, "/", kCheckpointsDir), config.train().keep_checkpoints()) {}

  absl::Status Start();
  absl::Status Run();

 private:
  bool StopRequested() const { return options_.stop != nullptr && options_.stop->load(); }
  absl::Status ImitationStage();
  absl::Status PpoStage();
  absl::Status AfterUpdate(MetricsRow* row, double collect_s, double update_s, int64_t steps);
  absl::Status WriteCheckpoint();
  void AddEpisodes(MetricsRow* row);
  absl::Status WriteMetrics(const MetricsRow& row);

  const proto::RunConfig config_;
  const TrainerOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  CheckpointStore store_;
  std::unique_ptr<RunDirLock> run_lock_;  // held while the run writes its dir

  proto::ModelSpec spec_;
  std::optional<nn::PolicyNet<float>> net_;
  std::optional<sim::SimParams> sim_params_;
  TrainingState state_;
  // The expert (imitation stage only).
  std::optional<proto::ModelWeights> expert_;
  std::optional<nn::PolicyNet<float>> expert_net_;
  std::vector<float> expert_params_;

  std::optional<ParallelCollector> collector_;  // the env copies and their stepping
  RolloutBatch batch_;
  std::vector<sim::FinishedEpisode> finished_;
  EpisodeWindow window_;
  std::ofstream metrics_;
  Clock::time_point start_time_ = Clock::now();
  int64_t last_checkpoint_version_ = -1;
};

absl::Status Training::Start() {
  const proto::TrainConfig& train = config_.train();
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config_.model());
  if (!spec.ok()) return spec.status();
  spec_ = *spec;
  absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(spec_);
  if (!net.ok()) return net.status();
  net_.emplace(*net);
  absl::StatusOr<sim::SimParams> sim_params = sim::SimParams::FromProto(config_.sim());
  if (!sim_params.ok()) return sim_params.status();
  sim_params_.emplace(*sim_params);

  absl::StatusOr<RunStart> start = StartRun(config_, spec_, options_.run_dir, store_, options_.resume);
  if (!start.ok()) return start.status();
  if (absl::Status s = CommitRunStart(config_, options_.run_dir, store_, &*start); !s.ok()) return s;
  run_lock_ = std::move(start->lock);
  state_ = std::move(start->state);
  expert_ = std::move(start->expert);
  uint64_t env_seed_base = EnvSeedBase(train.seed());
  if (start->resumed) {
    // Episode states are not checkpointed: the env copies restart from a fresh seed base.
    env_seed_base = ResumeEnvSeedBase(train.seed(), state_.counters.policy_version());
    last_checkpoint_version_ = state_.counters.policy_version();
    for (const std::string& note : start->notes) log_->warn("resume: {}", note);
    log_->info("resumed {} at policy version {} ({} PPO env steps, {} imitation env steps)",
               start->resumed_from, state_.counters.policy_version(), state_.counters.env_steps(),
               state_.counters.imitation_env_steps());
  }
  if (expert_.has_value()) {
    absl::StatusOr<nn::PolicyNet<float>> en = nn::PolicyNet<float>::Create(expert_->spec());
    if (!en.ok()) return en.status();
    expert_net_.emplace(*en);
    expert_params_.assign(expert_->parameters().begin(), expert_->parameters().end());
  }
  collector_.emplace(&*sim_params_, train.num_envs(), env_seed_base, std::max(1, options_.collect_threads));

  const std::string metrics_path = absl::StrCat(options_.run_dir, "/", kMetricsName);
  const bool append = options_.resume && std::filesystem::exists(metrics_path);
  metrics_.open(metrics_path, append ? std::ios::app : std::ios::trunc);
  if (!metrics_) return absl::InternalError(absl::StrCat("cannot open '", metrics_path, "'"));
  if (!append) metrics_ << absl::StrJoin(MetricsColumns(), ",") << "\n";

  log_->info("model: {}, {} parameters, {} forward FLOPs/sample", nn::DescribeArchitecture(spec_),
             net_->num_params(), nn::ForwardFlopsPerSample(spec_));
  if (expert_net_.has_value()) {
    log_->info("expert: {}, {} parameters", nn::DescribeArchitecture(expert_->spec()),
               expert_net_->num_params());
  }
  log_->info("envs: {} x {} steps per update, seed {}; collection on {} thread(s), updates on {}",
             train.num_envs(), train.steps_per_env(), train.seed(), collector_->num_threads(),
             state_.counters.phase() == proto::PHASE_IMITATION ? config_.imitation().num_threads()
                                                                : config_.ppo().num_threads());
  return absl::OkStatus();
}

void Training::AddEpisodes(MetricsRow* row) {
  double ret = 0, len = 0;
  for (const sim::FinishedEpisode& e : finished_) {
    window_.Add(e.stats);
    ret += e.stats.episode_return;
    len += e.stats.length;
  }
  row->episodes = static_cast<double>(finished_.size());
  if (!finished_.empty()) {
    row->ep_return_mean = ret / static_cast<double>(finished_.size());
    row->ep_length_mean = len / static_cast<double>(finished_.size());
  }
  row->ep_return_mean100 = window_.MeanReturn();
  row->ep_length_mean100 = window_.MeanLength();
  row->crash_rate100 = window_.CrashRate();
  row->offroad_rate100 = window_.OffroadRate();
  row->speed_mean100_mps = window_.MeanSpeedMps();
  row->distance_mean100_m = window_.MeanDistanceM();
  state_.counters.set_episodes(state_.counters.episodes() + static_cast<int64_t>(finished_.size()));
  finished_.clear();
}

absl::Status Training::WriteMetrics(const MetricsRow& row) {
  std::vector<std::string> cells;
  for (double v : row.Values()) cells.push_back(FormatMetricValue(v));
  metrics_ << absl::StrJoin(cells, ",") << "\n";
  metrics_.flush();
  if (!metrics_) return absl::InternalError("writing metrics.csv failed");
  return absl::OkStatus();
}

absl::Status Training::WriteCheckpoint() {
  const int64_t version = state_.counters.policy_version();
  const proto::Checkpoint ckpt =
      MakeCheckpoint(config_, spec_, state_, expert_.has_value() ? &*expert_ : nullptr);
  if (absl::Status s = store_.Save(ckpt, version); !s.ok()) return s;
  last_checkpoint_version_ = version;
  log_->info("checkpoint {}", store_.NumberedPath(version));
  return absl::OkStatus();
}

absl::Status Training::AfterUpdate(MetricsRow* row, double collect_s, double update_s,
                                   int64_t steps) {
  state_.counters.set_policy_version(state_.counters.policy_version() + 1);
  row->policy_version = static_cast<double>(state_.counters.policy_version());
  row->phase = static_cast<double>(state_.counters.phase());
  row->env_steps = static_cast<double>(state_.counters.env_steps());
  row->imitation_env_steps = static_cast<double>(state_.counters.imitation_env_steps());
  row->wall_s = Seconds(start_time_, Clock::now());
  row->collect_s = collect_s;
  row->update_s = update_s;
  row->steps_per_s = static_cast<double>(steps) / (collect_s + update_s);
  const float* log_std = state_.params.data() + net_->log_std_offset();
  row->log_std_mean = 0.5 * (log_std[0] + log_std[1]);
  AddEpisodes(row);
  if (absl::Status s = WriteMetrics(*row); !s.ok()) return s;
  const int every = config_.train().checkpoint_every_updates();
  if (every > 0 && state_.counters.policy_version() % every == 0) return WriteCheckpoint();
  return absl::OkStatus();
}

absl::Status Training::ImitationStage() {
  const proto::TrainConfig& train = config_.train();
  const ImitationOptions options = ImitationOptions::FromProto(config_.imitation());
  ImitationUpdater updater(&*net_, options);
  const PolicyRef expert{&*expert_net_, expert_params_.data()};
  while (state_.counters.imitation_env_steps() < train.imitation_env_steps() && !StopRequested()) {
    const Clock::time_point t0 = Clock::now();
    const PolicyRef student{&*net_, state_.params.data()};
    collector_->Collect(train.dagger() ? student : expert, &expert,
                       config_.imitation().deterministic_actions(), &state_.noise_rngs,
                       train.steps_per_env(), &batch_, &finished_);
    const Clock::time_point t1 = Clock::now();
    const ImitationStats stats = UpdateWithObsNormalizer(
        state_.obs_normalizer ? &*state_.obs_normalizer : nullptr, spec_, &batch_, &state_.params,
        [&] { return updater.Update(batch_, &state_.params, &state_.adam, &state_.learner_rng); });
    if (stats.skipped_steps > 0) {
      log_->warn("update of version {}: {} minibatch step(s) skipped: non-finite loss or gradient",
                 state_.counters.policy_version(), stats.skipped_steps);
    }
    const Clock::time_point t2 = Clock::now();
    state_.counters.set_imitation_env_steps(state_.counters.imitation_env_steps() + batch_.size());
    state_.counters.set_imitation_updates(state_.counters.imitation_updates() + 1);
    MetricsRow row;
    row.learning_rate = stats.learning_rate;
    row.imitation_loss = stats.loss;
    row.action_mse = stats.action_mse;
    row.value_mse = stats.value_mse;
    row.grad_norm = stats.grad_norm;
    if (absl::Status s = AfterUpdate(&row, Seconds(t0, t1), Seconds(t1, t2), batch_.size()); !s.ok()) {
      return s;
    }
    log_->info(
        "[imitation] update {} | env steps {}/{} ({:.1f}%) | action mse {:.5f} value mse {:.5f} | "
        "{} acting: return100 {:.2f} len100 {:.1f} crash {:.2f} | {:.0f} steps/s",
        state_.counters.imitation_updates(), state_.counters.imitation_env_steps(),
        train.imitation_env_steps(),
        100.0 * state_.counters.imitation_env_steps() / train.imitation_env_steps(), stats.action_mse,
        stats.value_mse, train.dagger() ? "student" : "expert", row.ep_return_mean100,
        row.ep_length_mean100, row.crash_rate100, row.steps_per_s);
  }
  if (state_.counters.imitation_env_steps() >= train.imitation_env_steps()) {
    // PPO starts from the imitated weights with a fresh optimiser.
    state_.counters.set_phase(proto::PHASE_PPO);
    state_.adam = nn::Adam(net_->num_params(), PpoOptions::FromProto(config_.ppo()).adam);
    window_ = EpisodeWindow();
    log_->info("imitation done after {} env steps; PPO starts", state_.counters.imitation_env_steps());
  }
  return absl::OkStatus();
}

absl::Status Training::PpoStage() {
  const proto::TrainConfig& train = config_.train();
  const PpoOptions options = PpoOptions::FromProto(config_.ppo());
  PpoUpdater updater(&*net_, options);
  int64_t end_steps = train.total_env_steps();
  if (options_.stop_at_env_steps > 0) end_steps = std::min(end_steps, options_.stop_at_env_steps);
  const bool stop_target = end_steps < train.total_env_steps();
  // The progress line's ETA: this stage's pace in this process (not the imitation stage's, nor the
  // steps a resumed run did before), to end_steps (the stop target when one is given).
  const Clock::time_point stage_start = Clock::now();
  const int64_t stage_start_steps = state_.counters.env_steps();
  while (state_.counters.env_steps() < end_steps && !StopRequested()) {
    const Clock::time_point t0 = Clock::now();
    collector_->Collect(PolicyRef{&*net_, state_.params.data()}, nullptr, false,
                       &state_.noise_rngs, train.steps_per_env(), &batch_, &finished_);
    const Clock::time_point t1 = Clock::now();
    state_.counters.set_env_steps(state_.counters.env_steps() + batch_.size());
    const double lr = PpoLearningRate(options, state_.counters.env_steps(), train.total_env_steps());
    const PpoStats stats = UpdateWithObsNormalizer(
        state_.obs_normalizer ? &*state_.obs_normalizer : nullptr, spec_, &batch_, &state_.params,
        [&] { return updater.Update(batch_, lr, &state_.params, &state_.adam, &state_.learner_rng); });
    if (stats.skipped_steps > 0) {
      log_->warn("update of version {}: {} minibatch step(s) skipped: non-finite loss or gradient",
                 state_.counters.policy_version(), stats.skipped_steps);
    }
    const Clock::time_point t2 = Clock::now();
    state_.counters.set_updates(state_.counters.updates() + 1);
    MetricsRow row;
    row.learning_rate = stats.learning_rate;
    row.policy_loss = stats.policy_loss;
    row.value_loss = stats.value_loss;
    row.entropy = stats.entropy;
    row.approx_kl = stats.approx_kl;
    row.clip_fraction = stats.clip_fraction;
    row.explained_variance = stats.explained_variance;
    row.grad_norm = stats.grad_norm;
    row.first_ratio_deviation = stats.first_minibatch_max_abs_ratio_deviation;
    row.early_stopped = stats.early_stopped ? 1 : 0;
    if (absl::Status s = AfterUpdate(&row, Seconds(t0, t1), Seconds(t1, t2), batch_.size()); !s.ok()) {
      return s;
    }
    const int64_t steps_now = state_.counters.env_steps();
    const double done = static_cast<double>(steps_now) / static_cast<double>(end_steps);
    const double stage_s = Seconds(stage_start, Clock::now());
    const double eta_s = static_cast<double>(std::max<int64_t>(end_steps - steps_now, 0)) * stage_s /
                         static_cast<double>(std::max<int64_t>(steps_now - stage_start_steps, 1));
    log_->info(
        "[ppo] update {} | env steps {}/{} ({:.1f}%){} | return100 {:.2f} len100 {:.1f} crash {:.2f} "
        "offroad {:.2f} | pg {:.4f} vf {:.4f} ent {:.3f} kl {:.4f} clip {:.3f} ev {:.3f} | "
        "{:.0f} steps/s (collect {:.2f} s, update {:.2f} s) | ETA {:.0f} s",
        state_.counters.updates(), steps_now, end_steps, 100 * done,
        stop_target ? absl::StrCat(" [stop target; run total ", train.total_env_steps(), "]")
                    : std::string(),
        row.ep_return_mean100, row.ep_length_mean100, row.crash_rate100, row.offroad_rate100,
        stats.policy_loss, stats.value_loss, stats.entropy, stats.approx_kl, stats.clip_fraction,
        stats.explained_variance, row.steps_per_s, row.collect_s, row.update_s, eta_s);
    if (stats.first_minibatch_max_abs_ratio_deviation >
        (state_.obs_normalizer ? ObsNormalizer::kRatioTolerance : 0.0)) {
      log_->warn("first minibatch ratio deviates from 1 by {} (the batch is not on-policy)",
                 stats.first_minibatch_max_abs_ratio_deviation);
    }
  }
  return absl::OkStatus();
}

absl::Status Training::Run() {
  if (state_.counters.phase() == proto::PHASE_IMITATION) {
    if (absl::Status s = ImitationStage(); !s.ok()) return s;
  }
  if (state_.counters.phase() == proto::PHASE_PPO && !StopRequested()) {
    if (absl::Status s = PpoStage(); !s.ok()) return s;
  }
  if (state_.counters.policy_version() != last_checkpoint_version_) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  log_->info("{} after {} PPO env steps, {} imitation env steps, {} episodes, {:.1f} s",
             StopRequested() ? "stopped" : "done", state_.counters.env_steps(),
             state_.counters.imitation_env_steps(), state_.counters.episodes(),
             Seconds(start_time_, Clock::now()));
  return absl::OkStatus();
}

}  // namespace

void EpisodeWindow::Add(const sim::EpisodeStats& stats) {
  episodes_.push_back(stats);
  while (episodes_.size() > capacity_) episodes_.pop_front();
}

namespace {
template <typename F>
double MeanOf(const std::deque<sim::EpisodeStats>& episodes, F f) {
  if (episodes.empty()) return kNaN;
  double s = 0;
  for (const sim::EpisodeStats& e : episodes) s += f(e);
  return s / static_cast<double>(episodes.size());
}
}  // namespace

double EpisodeWindow::MeanReturn() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return e.episode_return; });
}
double EpisodeWindow::MeanLength() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return double(e.length); });
}
double EpisodeWindow::CrashRate() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return e.crashed ? 1.0 : 0.0; });
}
double EpisodeWindow::OffroadRate() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return e.offroad ? 1.0 : 0.0; });
}
double EpisodeWindow::MeanSpeedMps() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return e.mean_speed_mps; });
}
double EpisodeWindow::MeanDistanceM() const {
  return MeanOf(episodes_, [](const sim::EpisodeStats& e) { return e.distance_m; });
}

const std::vector<std::string>& MetricsColumns() {
  static const std::vector<std::string> kColumns = {
      "policy_version", "phase", "env_steps", "imitation_env_steps", "wall_s", "steps_per_s",
      "collect_s", "update_s", "learning_rate", "policy_loss", "value_loss", "entropy",
      "approx_kl", "clip_fraction", "explained_variance", "grad_norm", "first_ratio_deviation",
      "early_stopped", "imitation_loss", "action_mse", "value_mse", "episodes", "ep_return_mean",
      "ep_length_mean", "ep_return_mean100", "ep_length_mean100", "crash_rate100",
      "offroad_rate100", "speed_mean100_mps", "distance_mean100_m", "log_std_mean"};
  return kColumns;
}

absl::Status RunTraining(const proto::RunConfig& config, const TrainerOptions& options,
                         const std::shared_ptr<spdlog::logger>& log) {
  Training training(config, options, log);
  if (absl::Status s = training.Start(); !s.ok()) return s;
  return training.Run();
}

}  // namespace avdrl::rl
