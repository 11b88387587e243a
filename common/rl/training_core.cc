#include "common/rl/training_core.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/nn/model_spec.h"
#include "common/rl/obs_normalizer.h"
#include "common/rl/run_start.h"

namespace avdrl::rl {

void EpisodeWindow::Add(const sim::EpisodeStats& stats) {
  episodes_.push_back(stats);
  while (episodes_.size() > capacity_) episodes_.pop_front();
}

namespace {
template <typename F>
double MeanOf(const std::deque<sim::EpisodeStats>& episodes, F f) {
  if (episodes.empty()) return MetricsRow::kNaN;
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

std::vector<double> MetricsRow::Values() const {
  return {policy_version, phase, env_steps, imitation_env_steps, wall_s, steps_per_s,
          collect_s, update_s, learning_rate, policy_loss, value_loss, entropy, approx_kl,
          clip_fraction, explained_variance, grad_norm, first_ratio_deviation, early_stopped,
          imitation_loss, action_mse, value_mse, episodes, ep_return_mean, ep_length_mean,
          ep_return_mean100, ep_length_mean100, crash_rate100, offroad_rate100,
          speed_mean100_mps, distance_mean100_m, log_std_mean};
}

void MetricsRow::SetTiming(double collect_seconds, double update_seconds, double wall_seconds,
                           int64_t steps) {
  collect_s = collect_seconds;
  update_s = update_seconds;
  wall_s = wall_seconds;
  steps_per_s = static_cast<double>(steps) / std::max(1e-9, collect_seconds + update_seconds);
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

absl::Status MetricsFile::Open(const std::string& path, const std::vector<std::string>& columns,
                               bool append) {
  path_ = path;
  columns_ = columns.size();
  out_.open(path, append ? std::ios::app : std::ios::trunc);
  if (!out_) return absl::InternalError(absl::StrCat("cannot open '", path, "'"));
  if (!append) out_ << absl::StrJoin(columns, ",") << "\n";
  return absl::OkStatus();
}

absl::Status MetricsFile::Write(const std::vector<double>& values) {
  if (values.size() != columns_) {
    return absl::InternalError(absl::StrCat("a metrics row of ", values.size(), " values for ",
                                            columns_, " columns of '", path_, "'"));
  }
  std::vector<std::string> cells;
  cells.reserve(values.size());
  for (double v : values) cells.push_back(FormatMetricValue(v));
  out_ << absl::StrJoin(cells, ",") << "\n";
  out_.flush();
  if (!out_) return absl::InternalError(absl::StrCat("writing '", path_, "' failed"));
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<TrainingCore>> TrainingCore::Create(
    const proto::RunConfig& config, TrainingState state, std::optional<proto::ModelWeights> expert,
    CheckpointStore* store, std::shared_ptr<spdlog::logger> log) {
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config.model());
  if (!spec.ok()) return spec.status();
  absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(*spec);
  if (!net.ok()) return net.status();
  if (state.params.size() != static_cast<size_t>(net->num_params())) {
    return absl::InvalidArgumentError(absl::StrCat("the training state has ", state.params.size(),
                                                   " parameters, the model ", net->num_params()));
  }
  return std::unique_ptr<TrainingCore>(new TrainingCore(config, *std::move(spec), *std::move(net),
                                                        std::move(state), std::move(expert), store,
                                                        std::move(log)));
}

TrainingCore::TrainingCore(const proto::RunConfig& config, proto::ModelSpec spec,
                           nn::PolicyNet<float> net, TrainingState state,
                           std::optional<proto::ModelWeights> expert, CheckpointStore* store,
                           std::shared_ptr<spdlog::logger> log)
    : config_(config),
      spec_(std::move(spec)),
      net_(std::move(net)),
      state_(std::move(state)),
      expert_(std::move(expert)),
      store_(store),
      log_(std::move(log)),
      ppo_(&*net_, PpoOptions::FromProto(config.ppo())),
      imitation_(&*net_, ImitationOptions::FromProto(config.imitation())) {
  if (imitating() && state_.counters.imitation_env_steps() >= config_.train().imitation_env_steps()) {
    // A checkpoint written at the last imitation update by a version that switched after it.
    state_.counters.set_phase(proto::PHASE_PPO);
    state_.adam = nn::Adam(net_->num_params(), ppo_.options().adam);
  }
}

bool TrainingCore::Done() const {
  return state_.counters.phase() == proto::PHASE_PPO &&
         state_.counters.env_steps() >= config_.train().total_env_steps();
}

void TrainingCore::AddEpisodes(const std::vector<sim::EpisodeStats>& episodes, MetricsRow* row) {
  double ret = 0, len = 0;
  for (const sim::EpisodeStats& e : episodes) {
    window_.Add(e);
    ret += e.episode_return;
    len += e.length;
  }
  row->episodes = static_cast<double>(episodes.size());
  if (!episodes.empty()) {
    row->ep_return_mean = ret / static_cast<double>(episodes.size());
    row->ep_length_mean = len / static_cast<double>(episodes.size());
  }
  row->ep_return_mean100 = window_.MeanReturn();
  row->ep_length_mean100 = window_.MeanLength();
  row->crash_rate100 = window_.CrashRate();
  row->offroad_rate100 = window_.OffroadRate();
  row->speed_mean100_mps = window_.MeanSpeedMps();
  row->distance_mean100_m = window_.MeanDistanceM();
  state_.counters.set_episodes(state_.counters.episodes() + static_cast<int64_t>(episodes.size()));
}

TrainStepResult TrainingCore::TrainStep(RolloutBatch* batch,
                                        const std::vector<sim::EpisodeStats>& episodes,
                                        bool expect_on_policy) {
  TrainStepResult result;
  MetricsRow& row = result.row;
  proto::TrainingCounters& c = state_.counters;
  ObsNormalizer* normalizer = state_.obs_normalizer ? &*state_.obs_normalizer : nullptr;
  int skipped = 0;
  if (imitating()) {
    const ImitationStats st = UpdateWithObsNormalizer(normalizer, spec_, batch, &state_.params, [&] {
      return imitation_.Update(*batch, &state_.params, &state_.adam, &state_.learner_rng);
    });
    skipped = st.skipped_steps;
    c.set_imitation_env_steps(c.imitation_env_steps() + batch->size());
    c.set_imitation_updates(c.imitation_updates() + 1);
    row.learning_rate = st.learning_rate;
    row.imitation_loss = st.loss;
    row.action_mse = st.action_mse;
    row.value_mse = st.value_mse;
    row.grad_norm = st.grad_norm;
  } else {
    c.set_env_steps(c.env_steps() + batch->size());
    const double lr = PpoLearningRate(ppo_.options(), c.env_steps(), config_.train().total_env_steps());
    const PpoStats st = UpdateWithObsNormalizer(normalizer, spec_, batch, &state_.params, [&] {
      return ppo_.Update(*batch, lr, &state_.params, &state_.adam, &state_.learner_rng);
    });
    skipped = st.skipped_steps;
    c.set_updates(c.updates() + 1);
    row.learning_rate = st.learning_rate;
    row.policy_loss = st.policy_loss;
    row.value_loss = st.value_loss;
    row.entropy = st.entropy;
    row.approx_kl = st.approx_kl;
    row.clip_fraction = st.clip_fraction;
    row.explained_variance = st.explained_variance;
    row.grad_norm = st.grad_norm;
    row.first_ratio_deviation = st.first_minibatch_max_abs_ratio_deviation;
    row.early_stopped = st.early_stopped ? 1 : 0;
    if (expect_on_policy && st.first_minibatch_max_abs_ratio_deviation >
                                (normalizer != nullptr ? ObsNormalizer::kRatioTolerance : 0.0)) {
      log_->warn("first minibatch ratio deviates from 1 by {} (the batch is not on-policy)",
                 st.first_minibatch_max_abs_ratio_deviation);
    }
  }
  if (skipped > 0) {
    log_->warn("update of version {}: {} minibatch step(s) skipped: non-finite loss or gradient",
               c.policy_version(), skipped);
  }
  c.set_policy_version(c.policy_version() + 1);
  row.policy_version = static_cast<double>(c.policy_version());
  row.phase = static_cast<double>(c.phase());
  row.env_steps = static_cast<double>(c.env_steps());
  row.imitation_env_steps = static_cast<double>(c.imitation_env_steps());
  const float* log_std = state_.params.data() + net_->log_std_offset();
  row.log_std_mean = 0.5 * (log_std[0] + log_std[1]);
  AddEpisodes(episodes, &row);
  if (imitating() && c.imitation_env_steps() >= config_.train().imitation_env_steps()) {
    // PPO starts from the imitated weights with a fresh optimiser and an empty episode window.
    c.set_phase(proto::PHASE_PPO);
    state_.adam = nn::Adam(net_->num_params(), ppo_.options().adam);
    window_ = EpisodeWindow();
    result.imitation_done = true;
  }
  return result;
}

bool TrainingCore::CheckpointDue() const {
  const int every = config_.train().checkpoint_every_updates();
  return every > 0 && state_.counters.policy_version() % every == 0;
}

absl::Status TrainingCore::SaveCheckpoint() {
  const int64_t version = state_.counters.policy_version();
  const proto::Checkpoint ckpt =
      MakeCheckpoint(config_, spec_, state_, expert_.has_value() ? &*expert_ : nullptr);
  if (absl::Status s = store_->Save(ckpt, version); !s.ok()) return s;
  last_checkpoint_version_ = version;
  return absl::OkStatus();
}

void LogResume(const RunStart& start, const proto::TrainingCounters& counters, spdlog::logger& log) {
  for (const std::string& note : start.notes) log.warn("resume: {}", note);
  log.info("resumed {} at policy version {} ({} PPO env steps, {} imitation env steps)",
           start.resumed_from, counters.policy_version(), counters.env_steps(),
           counters.imitation_env_steps());
}

void LogEnd(bool stopped, const proto::TrainingCounters& counters, double seconds, spdlog::logger& log) {
  log.info("{} after {} PPO env steps, {} imitation env steps, {} episodes, {:.1f} s",
           stopped ? "stopped" : "done", counters.env_steps(), counters.imitation_env_steps(),
           counters.episodes(), seconds);
}

}  // namespace avdrl::rl
