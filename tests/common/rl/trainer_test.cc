#include "common/rl/trainer.h"

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/util/csv.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "spdlog/sinks/null_sink.h"

namespace avdrl::rl {
namespace {

std::shared_ptr<spdlog::logger> QuietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

// Deletes the folders the tests made when the test program exits.
struct CreatedDirs {
  std::vector<std::string> dirs;
  ~CreatedDirs() {
    std::error_code ec;
    for (const std::string& d : dirs) std::filesystem::remove_all(d, ec);
  }
};
CreatedDirs& Created() {
  static CreatedDirs created;
  return created;
}

std::string RunDir(const std::string& name) {
  // The process id keeps concurrent test runs (ctest -j, several build folders) apart.
  const std::string dir = ::testing::TempDir() + "/avdrl_trainer_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(dir);
  Created().dirs.push_back(dir);
  return dir;
}

// A small, fast run: the paper's highway with 20 vehicles, a small MLP, 2 envs x 32 steps per
// update, 4 PPO updates, a checkpoint every 2.
proto::RunConfig SmallConfig() {
  proto::RunConfig c;
  const absl::Status s = ParseTextProto(R"pb(
    sim { lanes_count: 3 vehicles_count: 20 policy_frequency_hz: 5 duration_s: 10 }
    model { architecture: ARCH_MLP mlp_hidden_size: 32 feature_size: 16 head_hidden_size: 16 }
    ppo { minibatch_size: 32 num_epochs: 2 }
    imitation { minibatch_size: 32 num_epochs: 2 }
    train { seed: 3 num_envs: 2 steps_per_env: 32 total_env_steps: 256
            checkpoint_every_updates: 2 keep_checkpoints: 1 }
  )pb", "<test>", &c);
  EXPECT_TRUE(s.ok()) << s;
  EXPECT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
  return c;
}

absl::Status Train(const proto::RunConfig& c, const std::string& dir, bool resume) {
  TrainerOptions o;
  o.run_dir = dir;
  o.resume = resume;
  return RunTraining(c, o, QuietLog());
}

proto::Checkpoint Latest(const std::string& dir) {
  absl::StatusOr<proto::Checkpoint> c = ReadCheckpoint(dir + "/checkpoints/latest.pb");
  EXPECT_TRUE(c.ok()) << c.status();
  return c.ok() ? *c : proto::Checkpoint();
}

int MetricsRows(const std::string& dir) {
  absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
  EXPECT_TRUE(t.ok()) << t.status();
  if (!t.ok()) return -1;
  EXPECT_EQ(t->header, MetricsColumns());
  return static_cast<int>(t->rows.size());
}

TEST(TrainerTest, SameConfigAndSeedGiveBitIdenticalWeights) {
  const proto::RunConfig c = SmallConfig();
  const std::string a = RunDir("a"), b = RunDir("b");
  ASSERT_TRUE(Train(c, a, false).ok());
  ASSERT_TRUE(Train(c, b, false).ok());
  const proto::Checkpoint ca = Latest(a), cb = Latest(b);
  EXPECT_EQ(ca.counters().policy_version(), 4);
  EXPECT_EQ(ca.counters().env_steps(), 256);
  EXPECT_EQ(ca.counters().phase(), proto::PHASE_PPO);
  EXPECT_EQ(ca.adam().step(), 4 * 2 * 2);  // 4 updates x 2 epochs x 2 minibatches
  EXPECT_EQ(ca.parameters().size(), cb.parameters().size());
  EXPECT_TRUE(std::equal(ca.parameters().begin(), ca.parameters().end(), cb.parameters().begin()));
  EXPECT_EQ(ca.SerializeAsString(), cb.SerializeAsString());
  EXPECT_EQ(MetricsRows(a), 4);
  EXPECT_TRUE(std::filesystem::exists(a + "/config.pbtxt"));
  EXPECT_EQ(CheckpointStore(a + "/checkpoints", 1).List(), (std::vector<int64_t>{4}));
  // A different seed trains differently.
  proto::RunConfig other = c;
  other.mutable_train()->set_seed(4);
  const std::string d = RunDir("d");
  ASSERT_TRUE(Train(other, d, false).ok());
  EXPECT_NE(Latest(d).parameters(0), ca.parameters(0));
}

TEST(TrainerTest, ResumeContinuesAndGuardsTheRunDir) {
  proto::RunConfig c = SmallConfig();
  const std::string dir = RunDir("resume");
  ASSERT_TRUE(Train(c, dir, false).ok());
  // A second fresh start in the same folder is refused; resuming a folder without a run too.
  EXPECT_EQ(Train(c, dir, false).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(Train(c, RunDir("empty"), true).code(), absl::StatusCode::kNotFound);
  // Other training settings are refused on resume.
  proto::RunConfig changed = c;
  changed.mutable_ppo()->set_gamma(0.5);
  EXPECT_EQ(Train(changed, dir, true).code(), absl::StatusCode::kInvalidArgument);
  // Extending the run is allowed.
  c.mutable_train()->set_total_env_steps(384);
  const proto::Checkpoint before = Latest(dir);
  ASSERT_TRUE(Train(c, dir, true).ok());
  const proto::Checkpoint after = Latest(dir);
  EXPECT_EQ(after.counters().policy_version(), 6);
  EXPECT_EQ(after.counters().env_steps(), 384);
  EXPECT_EQ(after.adam().step(), before.adam().step() + 2 * 2 * 2);
  EXPECT_EQ(MetricsRows(dir), 6);
}

TEST(TrainerTest, ImitationStageThenPpo) {
  // An expert: the small baseline of a first run.
  const std::string expert_dir = RunDir("expert");
  ASSERT_TRUE(Train(SmallConfig(), expert_dir, false).ok());
  for (bool dagger : {false, true}) {
    proto::RunConfig c = SmallConfig();
    proto::ModelConfig* m = c.mutable_model();
    m->set_architecture(proto::ARCH_EGO_ATTENTION);
    m->set_attention_heads(2);
    m->set_feature_size(16);
    m->set_embedding_hidden_size(16);
    c.mutable_train()->set_expert_checkpoint(expert_dir + "/checkpoints/latest.pb");
    c.mutable_train()->set_imitation_env_steps(128);
    c.mutable_train()->set_total_env_steps(128);
    c.mutable_train()->set_dagger(dagger);
    ASSERT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
    const std::string dir = RunDir(dagger ? "dagger" : "student");
    ASSERT_TRUE(Train(c, dir, false).ok());
    const proto::Checkpoint ckpt = Latest(dir);
    EXPECT_EQ(ckpt.counters().imitation_env_steps(), 128);
    EXPECT_EQ(ckpt.counters().imitation_updates(), 2);
    EXPECT_EQ(ckpt.counters().updates(), 2);
    EXPECT_EQ(ckpt.counters().policy_version(), 4);
    EXPECT_EQ(ckpt.counters().phase(), proto::PHASE_PPO);
    ASSERT_TRUE(ckpt.has_expert());
    EXPECT_EQ(ckpt.expert().spec().architecture(), proto::ARCH_MLP);
    absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
    ASSERT_TRUE(t.ok());
    ASSERT_EQ(t->rows.size(), 4u);
    const int phase = t->Column("phase"), mse = t->Column("action_mse"), kl = t->Column("approx_kl");
    EXPECT_EQ(t->rows[0][phase], proto::PHASE_IMITATION);
    EXPECT_EQ(t->rows[3][phase], proto::PHASE_PPO);
    EXPECT_GE(t->rows[0][mse], 0.0);
    EXPECT_GE(t->rows[3][kl], 0.0);
  }
  // A missing expert is a clear error.
  proto::RunConfig c = SmallConfig();
  c.mutable_train()->set_expert_checkpoint(expert_dir + "/nope.pb");
  c.mutable_train()->set_imitation_env_steps(64);
  const absl::Status s = Train(c, RunDir("noexpert"), false);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("train.expert_checkpoint"), std::string::npos) << s;
}

TEST(TrainerTest, StopFlagCheckpointsAndReturns) {
  const std::string dir = RunDir("stop");
  std::atomic<bool> stop{true};
  TrainerOptions o;
  o.run_dir = dir;
  o.stop = &stop;
  ASSERT_TRUE(RunTraining(SmallConfig(), o, QuietLog()).ok());
  EXPECT_EQ(Latest(dir).counters().policy_version(), 0);
  o.stop = nullptr;
  o.resume = true;
  o.stop_at_env_steps = 128;
  ASSERT_TRUE(RunTraining(SmallConfig(), o, QuietLog()).ok());
  EXPECT_EQ(Latest(dir).counters().env_steps(), 128);
}

}  // namespace
}  // namespace avdrl::rl
