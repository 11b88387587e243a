#include "common/rl/checkpoint.h"

#include <cmath>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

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

std::string TempDir(const std::string& name) {
  // The process id keeps concurrent test runs (ctest -j, several build folders) apart.
  const std::string dir = ::testing::TempDir() + "/avdrl_ckpt_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(dir);
  Created().dirs.push_back(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

struct Fixture {
  proto::RunConfig config;
  proto::ModelSpec spec = *nn::MakeModelSpec(proto::ModelConfig());
  TrainingState state;
  Fixture() {
    config.mutable_train()->set_seed(5);
    state.params = nn::InitialParameters(spec, 1);
    state.adam = nn::Adam(spec.parameter_count(), nn::AdamOptions{});
    std::vector<float> g(state.params.size(), 0.01f);
    std::vector<float> p = state.params;
    state.adam.Step(g.data(), 1e-3, p.data());
    state.params = p;
    state.counters.set_env_steps(2048);
    state.counters.set_updates(1);
    state.counters.set_policy_version(1);
    state.counters.set_phase(proto::PHASE_PPO);
    state.learner_rng = sim::Rng(3);
    state.learner_rng.Next();
    state.noise_rngs = {sim::Rng(1), sim::Rng(2)};
  }
};

TEST(CheckpointTest, RoundTripRestoresEverything) {
  const Fixture f;
  proto::ModelWeights expert;
  *expert.mutable_spec() = f.spec;
  expert.mutable_parameters()->Add(f.state.params.begin(), f.state.params.end());
  const proto::Checkpoint ckpt = MakeCheckpoint(f.config, f.spec, f.state, &expert);
  ASSERT_TRUE(ValidateCheckpoint(ckpt).ok()) << ValidateCheckpoint(ckpt);
  const std::string path = TempDir("roundtrip") + "/c.pb";
  ASSERT_TRUE(WriteBinaryProtoFile(path, ckpt).ok());
  absl::StatusOr<proto::Checkpoint> read = ReadCheckpoint(path);
  ASSERT_TRUE(read.ok()) << read.status();
  TrainingState s = RestoreTrainingState(*read, nn::AdamOptions{});
  EXPECT_EQ(s.params, f.state.params);
  EXPECT_EQ(s.adam.m(), f.state.adam.m());
  EXPECT_EQ(s.adam.v(), f.state.adam.v());
  EXPECT_EQ(s.adam.step(), 1);
  EXPECT_EQ(s.counters.SerializeAsString(), f.state.counters.SerializeAsString());
  sim::Rng learner = f.state.learner_rng;
  EXPECT_EQ(s.learner_rng.Next(), learner.Next());
  ASSERT_EQ(s.noise_rngs.size(), 2u);
  EXPECT_TRUE(s.noise_rngs[1] == f.state.noise_rngs[1]);
  EXPECT_EQ(read->config().train().seed(), 5u);
  absl::StatusOr<proto::ModelWeights> e = ReadExpertModel(path);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->parameters_size(), f.spec.parameter_count());
}

TEST(CheckpointTest, BadCheckpointsAreDataLossNamingTheProblem) {
  const Fixture f;
  const proto::Checkpoint good = MakeCheckpoint(f.config, f.spec, f.state, nullptr);
  proto::Checkpoint c = good;
  c.mutable_parameters()->RemoveLast();
  EXPECT_EQ(ValidateCheckpoint(c).code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(ValidateCheckpoint(c).message().find("model parameters"), std::string::npos);
  c = good;
  c.set_parameters(10, NAN);
  EXPECT_NE(ValidateCheckpoint(c).message().find("parameters[10]"), std::string::npos);
  c = good;
  c.mutable_adam()->mutable_v()->Clear();
  EXPECT_NE(ValidateCheckpoint(c).message().find("adam.v"), std::string::npos);
  c = good;
  c.mutable_rng()->set_action_noise(1, "not a state");
  EXPECT_NE(ValidateCheckpoint(c).message().find("action_noise[1]"), std::string::npos);
  c = good;
  c.mutable_spec()->set_attention_heads(3);
  EXPECT_NE(ValidateCheckpoint(c).message().find("spec"), std::string::npos);
  c = good;
  c.set_format_version(9);
  EXPECT_NE(ValidateCheckpoint(c).message().find("format_version"), std::string::npos);

  const std::string dir = TempDir("bad");
  ASSERT_TRUE(WriteFileAtomic(dir + "/garbage.pb", "\xff\xff\xff not a proto").ok());
  EXPECT_EQ(ReadCheckpoint(dir + "/garbage.pb").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(ReadCheckpoint(dir + "/missing.pb").status().code(), absl::StatusCode::kNotFound);
  c = good;
  c.mutable_parameters()->RemoveLast();
  ASSERT_TRUE(WriteBinaryProtoFile(dir + "/short.pb", c).ok());
  const absl::Status s = ReadCheckpoint(dir + "/short.pb").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("short.pb"), std::string::npos) << s;
}

TEST(CheckpointStoreTest, KeepsTheNewestAndLatest) {
  const Fixture f;
  const std::string dir = TempDir("store") + "/checkpoints";  // created by Save
  CheckpointStore store(dir, 3);
  for (int64_t v = 1; v <= 6; ++v) {
    TrainingState s = f.state;
    s.counters.set_policy_version(v);
    ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, s, nullptr), v).ok());
  }
  EXPECT_EQ(store.List(), (std::vector<int64_t>{4, 5, 6}));
  absl::StatusOr<proto::Checkpoint> latest = ReadCheckpoint(store.LatestPath());
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest->counters().policy_version(), 6);
  EXPECT_TRUE(std::filesystem::exists(dir + "/ckpt-0000000006.pb"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/ckpt-0000000003.pb"));
}

}  // namespace
}  // namespace avdrl::rl
