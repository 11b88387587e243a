// The training core against its parts used by hand: the update is PpoUpdater's / ImitationUpdater's
// on a copy of the state (bit for bit), the counters and the metrics row are checked value by
// value, the phase switch, the checkpoint cadence and metrics.csv.
#include "common/rl/training_core.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "common/nn/model_spec.h"
#include "common/rl/config.h"
#include "common/rl/parallel_collector.h"
#include "common/rl/run_start.h"
#include "common/rl/seeds.h"
#include "common/sim/params.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "spdlog/sinks/null_sink.h"

namespace avdrl::rl {
namespace {

std::shared_ptr<spdlog::logger> QuietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

std::string TempDir(const std::string& name) {
  const std::string dir =
      ::testing::TempDir() + "/avdrl_core_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(dir);
  return dir;
}

proto::RunConfig SmallConfig() {
  proto::RunConfig c;
  const absl::Status s = ParseTextProto(R"pb(
    sim { lanes_count: 3 vehicles_count: 20 policy_frequency_hz: 5 duration_s: 4 }
    model { architecture: ARCH_MLP mlp_hidden_size: 32 feature_size: 16 head_hidden_size: 16 }
    ppo { minibatch_size: 32 num_epochs: 2 learning_rate_schedule: LR_LINEAR }
    imitation { minibatch_size: 32 num_epochs: 2 }
    train { seed: 5 num_envs: 2 steps_per_env: 32 total_env_steps: 256
            checkpoint_every_updates: 3 keep_checkpoints: 2 }
  )pb", "<test>", &c);
  EXPECT_TRUE(s.ok()) << s;
  EXPECT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
  return c;
}

// A fresh run's state (StartRun in a scratch folder, nothing committed).
RunStart Fresh(const proto::RunConfig& c, const std::string& dir) {
  const proto::ModelSpec spec = *nn::MakeModelSpec(c.model());
  CheckpointStore store(dir + "/checkpoints", 1);
  absl::StatusOr<RunStart> start = StartRun(c, spec, dir, store, false);
  EXPECT_TRUE(start.ok()) << start.status();
  return *std::move(start);
}

// One batch from the env copies: the student acting (labelled by `labeler` when given).
struct Collected {
  RolloutBatch batch;
  std::vector<sim::EpisodeStats> episodes;
};
Collected Collect(const proto::RunConfig& c, const TrainingCore& core, const PolicyRef* labeler,
                  std::vector<Rng>* noise, ParallelCollector* collector) {
  Collected out;
  std::vector<sim::FinishedEpisode> finished;
  collector->Collect(PolicyRef{&core.net(), core.state().params.data()}, labeler, false, noise,
                     c.train().steps_per_env(), &out.batch, &finished);
  for (const sim::FinishedEpisode& e : finished) out.episodes.push_back(e.stats);
  return out;
}

TEST(TrainingCoreTest, APpoStepIsThePpoUpdateWithItsCountersAndRow) {
  const proto::RunConfig c = SmallConfig();
  const std::string dir = TempDir("ppo");
  RunStart start = Fresh(c, dir);
  TrainingState by_hand = start.state;  // the oracle's copy
  CheckpointStore store(dir + "/checkpoints", 2);
  auto core = TrainingCore::Create(c, std::move(start.state), std::nullopt, &store, QuietLog());
  ASSERT_TRUE(core.ok()) << core.status();
  const sim::SimParams sim = *sim::SimParams::FromProto(c.sim());
  ParallelCollector collector(&sim, 2, EnvSeedBase(5), 1);
  std::vector<Rng> noise = (*core)->state().noise_rngs;
  Collected got = Collect(c, **core, nullptr, &noise, &collector);
  ASSERT_GT(got.episodes.size(), 0u) << "duration_s 4 ends an episode within 32 steps";
  RolloutBatch batch_copy = got.batch;

  const TrainStepResult r = (*core)->TrainStep(&got.batch, got.episodes, true);

  // The oracle: PpoUpdater on the copy, at the linear schedule's rate after 64 of 256 steps.
  const proto::ModelSpec spec = *nn::MakeModelSpec(c.model());
  const nn::PolicyNet<float> net = *nn::PolicyNet<float>::Create(spec);
  PpoUpdater ppo(&net, PpoOptions::FromProto(c.ppo()));
  const double lr = PpoLearningRate(ppo.options(), 64, 256);
  EXPECT_DOUBLE_EQ(lr, 3e-4 * (1 - 64.0 / 256));
  const PpoStats st = ppo.Update(batch_copy, lr, &by_hand.params, &by_hand.adam, &by_hand.learner_rng);
  EXPECT_EQ((*core)->state().params, by_hand.params);
  EXPECT_TRUE((*core)->state().learner_rng == by_hand.learner_rng);

  const proto::TrainingCounters& k = (*core)->counters();
  EXPECT_EQ(k.policy_version(), 1);
  EXPECT_EQ(k.env_steps(), 64);
  EXPECT_EQ(k.updates(), 1);
  EXPECT_EQ(k.imitation_env_steps(), 0);
  EXPECT_EQ(k.episodes(), static_cast<int64_t>(got.episodes.size()));
  const MetricsRow& row = r.row;
  EXPECT_FALSE(r.imitation_done);
  EXPECT_EQ(row.policy_version, 1);
  EXPECT_EQ(row.phase, proto::PHASE_PPO);
  EXPECT_EQ(row.env_steps, 64);
  EXPECT_EQ(row.learning_rate, st.learning_rate);
  EXPECT_EQ(row.policy_loss, st.policy_loss);
  EXPECT_EQ(row.value_loss, st.value_loss);
  EXPECT_EQ(row.approx_kl, st.approx_kl);
  EXPECT_EQ(row.early_stopped, st.early_stopped ? 1 : 0);
  EXPECT_TRUE(std::isnan(row.imitation_loss));
  EXPECT_TRUE(std::isnan(row.wall_s)) << "timing is the caller's";
  double ret = 0, crashes = 0;
  for (const sim::EpisodeStats& e : got.episodes) {
    ret += e.episode_return;
    crashes += e.crashed;
  }
  const double n = static_cast<double>(got.episodes.size());
  EXPECT_EQ(row.episodes, n);
  EXPECT_DOUBLE_EQ(row.ep_return_mean, ret / n);
  EXPECT_DOUBLE_EQ(row.ep_return_mean100, ret / n);
  EXPECT_DOUBLE_EQ(row.crash_rate100, crashes / n);
  const float* log_std = by_hand.params.data() + net.log_std_offset();
  EXPECT_DOUBLE_EQ(row.log_std_mean, 0.5 * (log_std[0] + log_std[1]));

  // The window keeps the last 100 episodes across updates.
  const std::vector<sim::EpisodeStats> more(150, got.episodes[0]);
  Collected second = Collect(c, **core, nullptr, &noise, &collector);
  const TrainStepResult r2 = (*core)->TrainStep(&second.batch, more, true);
  EXPECT_EQ((*core)->window().size(), 100u);
  double sum100 = 0;  // a naive loop over the window's 100 copies
  for (int i = 0; i < 100; ++i) sum100 += got.episodes[0].episode_return;
  EXPECT_DOUBLE_EQ(r2.row.ep_return_mean100, sum100 / 100);
  EXPECT_EQ((*core)->counters().episodes(), static_cast<int64_t>(n) + 150);
  std::filesystem::remove_all(dir);
}

TEST(TrainingCoreTest, TheImitationStageEndsInItsLastUpdateAndPpoStartsFresh) {
  proto::RunConfig c = SmallConfig();
  const std::string dir = TempDir("imitation");
  // The expert: a fresh PPO run's parameters, as a checkpoint file.
  {
    RunStart e = Fresh(c, dir + "/expert");
    CheckpointStore store(dir + "/expert/checkpoints", 1);
    const proto::ModelSpec spec = *nn::MakeModelSpec(c.model());
    ASSERT_TRUE(store.Save(MakeCheckpoint(c, spec, e.state, nullptr), 0).ok());
  }
  c.mutable_train()->set_expert_checkpoint(dir + "/expert/checkpoints/latest.pb");
  c.mutable_train()->set_imitation_env_steps(128);  // two updates of 2 x 32
  ASSERT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
  RunStart start = Fresh(c, dir + "/run");
  ASSERT_TRUE(start.expert.has_value());
  ASSERT_EQ(start.state.counters.phase(), proto::PHASE_IMITATION);
  CheckpointStore store(dir + "/run/checkpoints", 2);
  auto core = TrainingCore::Create(c, std::move(start.state), std::move(start.expert), &store, QuietLog());
  ASSERT_TRUE(core.ok()) << core.status();
  const sim::SimParams sim = *sim::SimParams::FromProto(c.sim());
  ParallelCollector collector(&sim, 2, EnvSeedBase(5), 1);
  const nn::PolicyNet<float> expert_net = *nn::PolicyNet<float>::Create((*core)->expert()->spec());
  const std::vector<float> expert_params((*core)->expert()->parameters().begin(),
                                         (*core)->expert()->parameters().end());
  const PolicyRef expert{&expert_net, expert_params.data()};
  std::vector<Rng> noise = (*core)->state().noise_rngs;

  Collected first = Collect(c, **core, &expert, &noise, &collector);
  TrainingState by_hand = (*core)->state();
  RolloutBatch copy = first.batch;
  const TrainStepResult r1 = (*core)->TrainStep(&first.batch, first.episodes, true);
  ImitationUpdater imitation(&expert_net, ImitationOptions::FromProto(c.imitation()));
  const ImitationStats st = imitation.Update(copy, &by_hand.params, &by_hand.adam, &by_hand.learner_rng);
  EXPECT_EQ((*core)->state().params, by_hand.params);
  EXPECT_EQ(r1.row.imitation_loss, st.loss);
  EXPECT_EQ(r1.row.action_mse, st.action_mse);
  EXPECT_TRUE(std::isnan(r1.row.policy_loss));
  EXPECT_FALSE(r1.imitation_done);
  EXPECT_TRUE((*core)->imitating());
  EXPECT_EQ((*core)->counters().imitation_env_steps(), 64);
  EXPECT_EQ((*core)->counters().imitation_updates(), 1);

  Collected second = Collect(c, **core, &expert, &noise, &collector);
  const TrainStepResult r2 = (*core)->TrainStep(&second.batch, second.episodes, true);
  EXPECT_TRUE(r2.imitation_done);
  // The row is the imitation update's (its phase and window); the state is PPO's, with a fresh
  // optimiser and an empty window.
  EXPECT_EQ(r2.row.phase, proto::PHASE_IMITATION);
  EXPECT_EQ(r2.row.policy_version, 2);
  EXPECT_FALSE((*core)->imitating());
  EXPECT_EQ((*core)->counters().phase(), proto::PHASE_PPO);
  EXPECT_EQ((*core)->counters().env_steps(), 0);
  EXPECT_EQ((*core)->state().adam.step(), 0);
  EXPECT_EQ((*core)->window().size(), 0u);
  if (first.episodes.size() + second.episodes.size() > 0) {
    EXPECT_FALSE(std::isnan(r2.row.ep_return_mean100));
  }

  // A state saved in the imitation phase with its steps done (as older versions wrote at the last
  // imitation update) starts in PPO.
  TrainingState done_state = by_hand;
  done_state.counters.set_phase(proto::PHASE_IMITATION);
  done_state.counters.set_imitation_env_steps(128);
  auto resumed = TrainingCore::Create(c, done_state, (*core)->expert(), &store, QuietLog());
  ASSERT_TRUE(resumed.ok());
  EXPECT_FALSE((*resumed)->imitating());
  EXPECT_EQ((*resumed)->state().adam.step(), 0);
  std::filesystem::remove_all(dir);
}

TEST(TrainingCoreTest, CheckpointsFollowTheCadenceAndAShapeMismatchIsAnError) {
  const proto::RunConfig c = SmallConfig();  // checkpoint_every_updates: 3
  const std::string dir = TempDir("cadence");
  RunStart start = Fresh(c, dir);
  CheckpointStore store(dir + "/checkpoints", 2);
  TrainingState wrong = start.state;
  wrong.params.pop_back();
  auto bad = TrainingCore::Create(c, wrong, std::nullopt, &store, QuietLog());
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(std::string(bad.status().message()).find("parameters"), std::string::npos) << bad.status();

  auto core = TrainingCore::Create(c, std::move(start.state), std::nullopt, &store, QuietLog());
  ASSERT_TRUE(core.ok());
  const sim::SimParams sim = *sim::SimParams::FromProto(c.sim());
  ParallelCollector collector(&sim, 2, EnvSeedBase(5), 1);
  std::vector<Rng> noise = (*core)->state().noise_rngs;
  std::vector<int64_t> due;
  EXPECT_TRUE((*core)->HasUnsavedUpdates()) << "a fresh run has no checkpoint yet";
  while (!(*core)->Done()) {
    Collected b = Collect(c, **core, nullptr, &noise, &collector);
    (*core)->TrainStep(&b.batch, b.episodes, true);
    if ((*core)->CheckpointDue()) {
      due.push_back((*core)->counters().policy_version());
      ASSERT_TRUE((*core)->SaveCheckpoint().ok());
      EXPECT_FALSE((*core)->HasUnsavedUpdates());
    }
  }
  EXPECT_EQ(due, (std::vector<int64_t>{3}));  // 256 / 64 = 4 updates
  EXPECT_EQ((*core)->counters().policy_version(), 4);
  EXPECT_TRUE((*core)->HasUnsavedUpdates());
  ASSERT_TRUE((*core)->SaveCheckpoint().ok());
  EXPECT_EQ(store.List(), (std::vector<int64_t>{3, 4}));
  absl::StatusOr<proto::Checkpoint> latest = ReadCheckpoint(store.LatestPath());
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest->counters().policy_version(), 4);
  EXPECT_EQ(latest->counters().env_steps(), 256);
  std::filesystem::remove_all(dir);
}

TEST(MetricsFileTest, HeaderOnceRowsFlushedAndAShortRowIsAnError) {
  const std::string dir = TempDir("metrics");
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/metrics.csv";
  ASSERT_EQ(MetricsRow().Values().size(), MetricsColumns().size());
  MetricsRow row;
  row.policy_version = 1;
  row.SetTiming(0.5, 1.5, 7, 400);
  EXPECT_EQ(row.steps_per_s, 200);
  EXPECT_EQ(row.wall_s, 7);
  {
    MetricsFile f;
    ASSERT_TRUE(f.Open(path, {"a", "b"}, false).ok());
    ASSERT_TRUE(f.Write({1, 0.25}).ok());
    const absl::Status s = f.Write({1});
    EXPECT_FALSE(s.ok());
    EXPECT_NE(std::string(s.message()).find("1 values for 2 columns"), std::string::npos) << s;
  }
  {
    MetricsFile f;
    ASSERT_TRUE(f.Open(path, {"a", "b"}, true).ok());
    ASSERT_TRUE(f.Write({2, MetricsRow::kNaN}).ok());
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    EXPECT_EQ(text.str(), "a,b\n1,0.25\n2,nan\n");
  }
  MetricsFile f;
  const absl::Status s = f.Open(dir + "/no/such/dir/metrics.csv", {"a"}, false);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find("no/such/dir"), std::string::npos) << s;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace avdrl::rl
