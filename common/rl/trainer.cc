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

constexpr char kMetricsName[] = "metrics.csv";
constexpr char kCheckpointsDir[] = "checkpoints";

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Everything one training process holds: the training core, the env copies that feed it, and the
// run dir. Built by Start, driven by Run.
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
  // Trains on batch_ and finished_, writes the row and any checkpoint due.
  absl::StatusOr<TrainStepResult> Step(Clock::time_point collect_start, Clock::time_point collect_end);
  absl::Status WriteCheckpoint();

  const proto::RunConfig config_;
  const TrainerOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  CheckpointStore store_;
  std::unique_ptr<RunDirLock> run_lock_;  // held while the run writes its dir
  std::unique_ptr<TrainingCore> core_;
  std::optional<sim::SimParams> sim_params_;
  // The expert's network (imitation stage only).
  std::optional<nn::PolicyNet<float>> expert_net_;
  std::vector<float> expert_params_;

  std::optional<ParallelCollector> collector_;  // the env copies and their stepping
  RolloutBatch batch_;
  std::vector<sim::FinishedEpisode> finished_;
  MetricsFile metrics_;
  Clock::time_point start_time_ = Clock::now();
};

absl::Status Training::Start() {
  const proto::TrainConfig& train = config_.train();
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config_.model());
  if (!spec.ok()) return spec.status();
  absl::StatusOr<sim::SimParams> sim_params = sim::SimParams::FromProto(config_.sim());
  if (!sim_params.ok()) return sim_params.status();
  sim_params_.emplace(*sim_params);

  absl::StatusOr<RunStart> start = StartRun(config_, *spec, options_.run_dir, store_, options_.resume);
  if (!start.ok()) return start.status();
  if (absl::Status s = CommitRunStart(config_, options_.run_dir, store_, &*start); !s.ok()) return s;
  run_lock_ = std::move(start->lock);
  absl::StatusOr<std::unique_ptr<TrainingCore>> core =
      TrainingCore::Create(config_, std::move(start->state), std::move(start->expert), &store_, log_);
  if (!core.ok()) return core.status();
  core_ = *std::move(core);
  const proto::TrainingCounters& counters = core_->counters();
  uint64_t env_seed_base = EnvSeedBase(train.seed());
  if (start->resumed) {
    // Episode states are not checkpointed: the env copies restart from a fresh seed base.
    env_seed_base = ResumeEnvSeedBase(train.seed(), counters.policy_version());
    core_->MarkCheckpointed();
    LogResume(*start, counters, *log_);
  }
  if (core_->expert().has_value()) {
    absl::StatusOr<nn::PolicyNet<float>> en = nn::PolicyNet<float>::Create(core_->expert()->spec());
    if (!en.ok()) return en.status();
    expert_net_.emplace(*en);
    expert_params_.assign(core_->expert()->parameters().begin(), core_->expert()->parameters().end());
  }
  collector_.emplace(&*sim_params_, train.num_envs(), env_seed_base, std::max(1, options_.collect_threads));

  const std::string metrics_path = absl::StrCat(options_.run_dir, "/", kMetricsName);
  const bool append = options_.resume && std::filesystem::exists(metrics_path);
  if (absl::Status s = metrics_.Open(metrics_path, MetricsColumns(), append); !s.ok()) return s;

  log_->info("model: {}, {} parameters, {} forward FLOPs/sample", nn::DescribeArchitecture(core_->spec()),
             core_->net().num_params(), nn::ForwardFlopsPerSample(core_->spec()));
  if (expert_net_.has_value()) {
    log_->info("expert: {}, {} parameters", nn::DescribeArchitecture(core_->expert()->spec()),
               expert_net_->num_params());
  }
  log_->info("envs: {} x {} steps per update, seed {}; collection on {} thread(s), updates on {}",
             train.num_envs(), train.steps_per_env(), train.seed(), collector_->num_threads(),
             core_->imitating() ? config_.imitation().num_threads() : config_.ppo().num_threads());
  return absl::OkStatus();
}

absl::Status Training::WriteCheckpoint() {
  if (absl::Status s = core_->SaveCheckpoint(); !s.ok()) return s;
  log_->info("checkpoint {}", store_.NumberedPath(core_->last_checkpoint_version()));
  return absl::OkStatus();
}

absl::StatusOr<TrainStepResult> Training::Step(Clock::time_point collect_start,
                                               Clock::time_point collect_end) {
  std::vector<sim::EpisodeStats> episodes;
  episodes.reserve(finished_.size());
  for (const sim::FinishedEpisode& e : finished_) episodes.push_back(e.stats);
  finished_.clear();
  TrainStepResult result = core_->TrainStep(&batch_, episodes, /*expect_on_policy=*/true);
  const Clock::time_point t2 = Clock::now();
  result.row.SetTiming(Seconds(collect_start, collect_end), Seconds(collect_end, t2),
                       Seconds(start_time_, t2), batch_.size());
  if (absl::Status s = metrics_.Write(result.row.Values()); !s.ok()) return s;
  if (core_->CheckpointDue()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  return result;
}

absl::Status Training::ImitationStage() {
  const proto::TrainConfig& train = config_.train();
  const PolicyRef expert{&*expert_net_, expert_params_.data()};
  while (core_->imitating() && !StopRequested()) {
    const Clock::time_point t0 = Clock::now();
    const PolicyRef student{&core_->net(), core_->state().params.data()};
    collector_->Collect(train.dagger() ? student : expert, &expert,
                        config_.imitation().deterministic_actions(), &core_->state().noise_rngs,
                        train.steps_per_env(), &batch_, &finished_);
    absl::StatusOr<TrainStepResult> step = Step(t0, Clock::now());
    if (!step.ok()) return step.status();
    const MetricsRow& row = step->row;
    const proto::TrainingCounters& c = core_->counters();
    log_->info(
        "[imitation] update {} | env steps {}/{} ({:.1f}%) | action mse {:.5f} value mse {:.5f} | "
        "{} acting: return100 {:.2f} len100 {:.1f} crash {:.2f} | {:.0f} steps/s",
        c.imitation_updates(), c.imitation_env_steps(), train.imitation_env_steps(),
        100.0 * c.imitation_env_steps() / train.imitation_env_steps(), row.action_mse,
        row.value_mse, train.dagger() ? "student" : "expert", row.ep_return_mean100,
        row.ep_length_mean100, row.crash_rate100, row.steps_per_s);
    if (step->imitation_done) {
      log_->info("imitation done after {} env steps; PPO starts", c.imitation_env_steps());
    }
  }
  return absl::OkStatus();
}

absl::Status Training::PpoStage() {
  const proto::TrainConfig& train = config_.train();
  int64_t end_steps = train.total_env_steps();
  if (options_.stop_at_env_steps > 0) end_steps = std::min(end_steps, options_.stop_at_env_steps);
  const bool stop_target = end_steps < train.total_env_steps();
  // The progress line's ETA: this stage's pace in this process (not the imitation stage's, nor the
  // steps a resumed run did before), to end_steps (the stop target when one is given).
  const Clock::time_point stage_start = Clock::now();
  const int64_t stage_start_steps = core_->counters().env_steps();
  while (core_->counters().env_steps() < end_steps && !StopRequested()) {
    const Clock::time_point t0 = Clock::now();
    collector_->Collect(PolicyRef{&core_->net(), core_->state().params.data()}, nullptr, false,
                        &core_->state().noise_rngs, train.steps_per_env(), &batch_, &finished_);
    absl::StatusOr<TrainStepResult> step = Step(t0, Clock::now());
    if (!step.ok()) return step.status();
    const MetricsRow& row = step->row;
    const proto::TrainingCounters& c = core_->counters();
    const int64_t steps_now = c.env_steps();
    const double done = static_cast<double>(steps_now) / static_cast<double>(end_steps);
    const double stage_s = Seconds(stage_start, Clock::now());
    const double eta_s = static_cast<double>(std::max<int64_t>(end_steps - steps_now, 0)) * stage_s /
                         static_cast<double>(std::max<int64_t>(steps_now - stage_start_steps, 1));
    log_->info(
        "[ppo] update {} | env steps {}/{} ({:.1f}%){} | return100 {:.2f} len100 {:.1f} crash {:.2f} "
        "offroad {:.2f} | pg {:.4f} vf {:.4f} ent {:.3f} kl {:.4f} clip {:.3f} ev {:.3f} | "
        "{:.0f} steps/s (collect {:.2f} s, update {:.2f} s) | ETA {:.0f} s",
        c.updates(), steps_now, end_steps, 100 * done,
        stop_target ? absl::StrCat(" [stop target; run total ", train.total_env_steps(), "]")
                    : std::string(),
        row.ep_return_mean100, row.ep_length_mean100, row.crash_rate100, row.offroad_rate100,
        row.policy_loss, row.value_loss, row.entropy, row.approx_kl, row.clip_fraction,
        row.explained_variance, row.steps_per_s, row.collect_s, row.update_s, eta_s);
  }
  return absl::OkStatus();
}

absl::Status Training::Run() {
  if (core_->imitating()) {
    if (absl::Status s = ImitationStage(); !s.ok()) return s;
  }
  if (!core_->imitating() && !StopRequested()) {
    if (absl::Status s = PpoStage(); !s.ok()) return s;
  }
  if (core_->HasUnsavedUpdates()) {
    if (absl::Status s = WriteCheckpoint(); !s.ok()) return s;
  }
  LogEnd(StopRequested(), core_->counters(), Seconds(start_time_, Clock::now()), *log_);
  return absl::OkStatus();
}

}  // namespace

absl::Status RunTraining(const proto::RunConfig& config, const TrainerOptions& options,
                         const std::shared_ptr<spdlog::logger>& log) {
  Training training(config, options, log);
  if (absl::Status s = training.Start(); !s.ok()) return s;
  return training.Run();
}

}  // namespace avdrl::rl
