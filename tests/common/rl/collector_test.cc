#include "common/rl/collector.h"

#include <cmath>
#include <vector>

#include "common/nn/gaussian.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/nn/random.h"
#include "common/rl/seeds.h"
#include "gtest/gtest.h"
#include "tests/common/rl/point_env.h"

namespace avdrl::rl {
namespace {

struct Fixture {
  proto::ModelSpec spec;
  std::optional<nn::PolicyNet<float>> net;
  std::vector<float> params;
  Fixture(proto::Architecture arch, uint64_t seed) {
    proto::ModelConfig c;
    c.set_architecture(arch);
    spec = *nn::MakeModelSpec(c);
    net.emplace(*nn::PolicyNet<float>::Create(spec));
    params = nn::InitialParameters(spec, seed);
    params[net->log_std_offset()] = 0.7f;  // wide enough to hit PointEnv's walls now and then
    params[net->log_std_offset() + 1] = 0.7f;
  }
  PolicyRef ref() const { return PolicyRef{&*net, params.data()}; }
};

TEST(CollectorTest, BatchIsConsistentWithThePolicy) {
  const Fixture f(proto::ARCH_EGO_ATTENTION, 3);
  const int envs = 4, steps = 60;
  const uint64_t seed = 77;
  testing::PointEnv env(envs, 1);
  std::vector<Rng> noise;
  for (int e = 0; e < envs; ++e) noise.emplace_back(ActionNoiseSeed(seed, e));
  RolloutCollector collector;
  RolloutBatch batch;
  std::vector<sim::FinishedEpisode> episodes;
  collector.Collect(&env, f.ref(), nullptr, false, &noise, steps, &batch, &episodes);
  ASSERT_TRUE(ValidateRolloutBatch(batch, false).ok());
  EXPECT_TRUE(batch.expert_means.empty());
  EXPECT_GE(episodes.size(), 6u);  // 20-step truncations, plus wall terminations

  // Every stored number is the policy's on the stored observation, bit for bit, and the noise of
  // env e is the Box-Muller stream of ActionNoiseSeed(seed, e).
  std::vector<Rng> replay;
  for (int e = 0; e < envs; ++e) replay.emplace_back(ActionNoiseSeed(seed, e));
  nn::InferenceWorkspace<float> ws;
  nn::PolicyOutputs<float> out;
  int truncations = 0, terminations = 0;
  for (int t = 0; t < steps; ++t) {
    for (int e = 0; e < envs; ++e) {
      const int64_t k = int64_t{t} * envs + e;
      f.net->Infer(f.params.data(), batch.observations.data() + k * kObsSize, 1, &ws, &out);
      EXPECT_EQ(batch.values[k], out.value(0, 0));
      float expected[2];
      nn::SampleGaussian(out.mean.data(), out.log_std.data(), 2, &replay[e], expected);
      EXPECT_EQ(batch.actions[2 * k], expected[0]);
      EXPECT_EQ(batch.actions[2 * k + 1], expected[1]);
      EXPECT_EQ(batch.log_probs[k], nn::GaussianLogProb(out.mean.data(), out.log_std.data(), expected, 2));
      const bool bootstrap = batch.truncated[k] && !batch.terminated[k];
      truncations += bootstrap;
      terminations += batch.terminated[k];
      if (bootstrap) {
        EXPECT_NE(batch.final_values[k], 0.0f);
      } else {
        EXPECT_EQ(batch.final_values[k], 0.0f);
      }
    }
  }
  EXPECT_GT(truncations, 3);
  EXPECT_GT(terminations, 0);
  for (int e = 0; e < envs; ++e) EXPECT_TRUE(replay[e] == noise[e]);
  f.net->Infer(f.params.data(), env.observations(), envs, &ws, &out);
  for (int e = 0; e < envs; ++e) EXPECT_EQ(batch.last_values[e], out.value(0, e));
}

TEST(CollectorTest, DeterministicActionsAndExpertLabels) {
  const Fixture student(proto::ARCH_EGO_ATTENTION, 3);
  const Fixture expert(proto::ARCH_MLP, 9);
  const int envs = 2, steps = 10;
  testing::PointEnv env(envs, 2);
  std::vector<Rng> noise = {Rng(1), Rng(2)};
  const std::vector<Rng> before = noise;
  RolloutCollector collector;
  RolloutBatch batch;
  std::vector<sim::FinishedEpisode> episodes;
  const PolicyRef expert_ref = expert.ref();
  collector.Collect(&env, student.ref(), &expert_ref, true, &noise, steps, &batch, &episodes);
  ASSERT_TRUE(ValidateRolloutBatch(batch, true).ok());
  EXPECT_TRUE(noise[0] == before[0]);
  EXPECT_TRUE(noise[1] == before[1]);
  nn::InferenceWorkspace<float> ws;
  nn::PolicyOutputs<float> s, x;
  for (int64_t k = 0; k < batch.size(); ++k) {
    student.net->Infer(student.params.data(), batch.observations.data() + k * kObsSize, 1, &ws, &s);
    expert.net->Infer(expert.params.data(), batch.observations.data() + k * kObsSize, 1, &ws, &x);
    EXPECT_EQ(batch.actions[2 * k], s.mean(0, 0));
    EXPECT_EQ(batch.actions[2 * k + 1], s.mean(1, 0));
    EXPECT_EQ(batch.expert_means[2 * k], x.mean(0, 0));
    EXPECT_EQ(batch.expert_means[2 * k + 1], x.mean(1, 0));
    EXPECT_EQ(batch.expert_values[k], x.value(0, 0));
  }
}

TEST(RolloutBatchTest, ValidationNamesTheArray) {
  RolloutBatch b;
  EXPECT_EQ(ValidateRolloutBatch(b, false).code(), absl::StatusCode::kInvalidArgument);
  b.Resize(2, 3, false);
  std::fill(b.observations.begin(), b.observations.end(), 0.0f);
  std::fill(b.actions.begin(), b.actions.end(), 0.0f);
  std::fill(b.log_probs.begin(), b.log_probs.end(), 0.0f);
  std::fill(b.values.begin(), b.values.end(), 0.0f);
  std::fill(b.rewards.begin(), b.rewards.end(), 0.0f);
  std::fill(b.terminated.begin(), b.terminated.end(), 0);
  std::fill(b.truncated.begin(), b.truncated.end(), 0);
  std::fill(b.final_values.begin(), b.final_values.end(), 0.0f);
  std::fill(b.last_values.begin(), b.last_values.end(), 0.0f);
  EXPECT_TRUE(ValidateRolloutBatch(b, false).ok());
  EXPECT_NE(ValidateRolloutBatch(b, true).message().find("expert_means"), std::string::npos);
  b.rewards[4] = NAN;
  EXPECT_NE(ValidateRolloutBatch(b, false).message().find("rewards[4]"), std::string::npos);
  b.rewards[4] = 0;
  b.truncated[1] = 7;
  EXPECT_NE(ValidateRolloutBatch(b, false).message().find("truncated[1]"), std::string::npos);
  b.truncated[1] = 0;
  b.last_values.pop_back();
  EXPECT_NE(ValidateRolloutBatch(b, false).message().find("last_values"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::rl
