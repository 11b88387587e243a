// Learning tests that can fail: PPO on a small continuous-control task and imitation of a
// baseline expert on the paper's highway, with fixed seeds and stated thresholds. A few seconds in
// Release; labelled slow (the sanitizer run skips them).
#include <cmath>
#include <cstdio>
#include <vector>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/rl/collector.h"
#include "common/rl/imitation.h"
#include "common/rl/ppo.h"
#include "common/rl/vector_env.h"
#include "common/sim/params.h"
#include "gtest/gtest.h"
#include "tests/common/rl/point_env.h"

namespace avdrl::rl {
namespace {

proto::ModelConfig Config(proto::Architecture arch, int heads) {
  proto::ModelConfig c;
  c.set_architecture(arch);
  c.set_attention_heads(heads);
  return c;
}

// PPO learns the point-reaching task: from a random policy's mean return of about -15 to better
// than kTargetReturn over the last 100 episodes within kUpdates x 16 envs x 64 steps = 65,536
// steps (seeded, so the result is fixed; the threshold leaves margin for other seeds too).
TEST(PpoLearningTest, ReachesTheTargetReturnOnPointEnv) {
  constexpr double kTargetReturn = -6.0;
  constexpr int kUpdates = 64;
  constexpr int kEnvs = 16, kSteps = 64;
  proto::ModelConfig config;
  config.set_architecture(proto::ARCH_MLP);
  config.set_mlp_hidden_size(64);
  config.set_feature_size(32);
  config.set_head_hidden_size(32);
  const proto::ModelSpec spec = *nn::MakeModelSpec(config);
  const nn::PolicyNet<float> net = *nn::PolicyNet<float>::Create(spec);
  std::vector<float> params = nn::InitialParameters(spec, 1);
  PpoOptions options;  // SB3's defaults, but a 1e-3 learning rate and a 0.9 discount
  options.learning_rate = 1e-3;
  options.gamma = 0.9;
  PpoUpdater updater(&net, options);
  nn::Adam adam(net.num_params(), options.adam);
  Rng rng(3);
  testing::PointEnv env(kEnvs, 5);
  std::vector<Rng> noise;
  for (int e = 0; e < kEnvs; ++e) noise.emplace_back(1000 + e);
  RolloutCollector collector;
  RolloutBatch batch;
  std::vector<double> returns;
  double first = 0;
  for (int u = 0; u < kUpdates; ++u) {
    std::vector<sim::FinishedEpisode> episodes;
    collector.Collect(&env, PolicyRef{&net, params.data()}, nullptr, false, &noise, kSteps, &batch, &episodes);
    for (const auto& e : episodes) returns.push_back(e.stats.episode_return);
    if (u == 0) {
      for (const auto& e : episodes) first += e.stats.episode_return / episodes.size();
    }
    const PpoStats stats = updater.Update(batch, options.learning_rate, &params, &adam, &rng);
    EXPECT_EQ(stats.first_minibatch_max_abs_ratio_deviation, 0.0);
  }
  double last100 = 0;
  for (size_t k = returns.size() - 100; k < returns.size(); ++k) last100 += returns[k] / 100;
  std::printf("point env: first update mean return %.2f, last 100 episodes %.2f\n", first, last100);
  EXPECT_LT(first, -10.0);
  EXPECT_GT(last100, kTargetReturn);
}

// The 2-head student imitates a baseline expert on the paper's highway: the mean squared error
// between their action means on fresh observations falls from the initial value (about 0.1)
// below kBound after kUpdates imitation updates of 8 envs x 128 steps.
TEST(ImitationLearningTest, StudentActionErrorFallsBelowBound) {
  constexpr double kBound = 0.005;
  constexpr int kUpdates = 8;
  constexpr int kEnvs = 8, kSteps = 128;
  const proto::ModelSpec expert_spec = *nn::MakeModelSpec(Config(proto::ARCH_MLP, 0));
  const nn::PolicyNet<float> expert = *nn::PolicyNet<float>::Create(expert_spec);
  std::vector<float> expert_params = nn::InitialParameters(expert_spec, 21);
  // A decisive expert: its action head scaled up from the init's 0.01 gain, a small log_std.
  const proto::TensorInfo* out_w = nn::FindTensor(expert_spec, "policy.out.weight");
  for (int64_t k = 0; k < out_w->shape(0) * out_w->shape(1); ++k) expert_params[out_w->offset() + k] *= 150;
  expert_params[expert.log_std_offset()] = -1.5f;
  expert_params[expert.log_std_offset() + 1] = -1.5f;

  const proto::ModelSpec spec = *nn::MakeModelSpec(Config(proto::ARCH_EGO_ATTENTION, 2));
  const nn::PolicyNet<float> student = *nn::PolicyNet<float>::Create(spec);
  std::vector<float> params = nn::InitialParameters(spec, 22);

  proto::SimConfig sim_config;
  sim_config.set_lanes_count(3);
  sim_config.set_policy_frequency_hz(5);
  const sim::SimParams sim_params = *sim::SimParams::FromProto(sim_config);
  SimVectorEnv env(&sim_params, kEnvs, 1);
  SimVectorEnv held_out_env(&sim_params, kEnvs, 999);
  std::vector<Rng> noise;
  for (int e = 0; e < kEnvs; ++e) noise.emplace_back(50 + e);
  const PolicyRef expert_ref{&expert, expert_params.data()};
  RolloutCollector collector;
  RolloutBatch held_out;
  std::vector<sim::FinishedEpisode> episodes;
  collector.Collect(&held_out_env, expert_ref, &expert_ref, false, &noise, kSteps, &held_out, &episodes);

  auto action_mse = [&] {
    nn::InferenceWorkspace<float> ws;
    nn::PolicyOutputs<float> out;
    student.Infer(params.data(), held_out.observations.data(), static_cast<int>(held_out.size()), &ws, &out);
    double se = 0;
    for (int64_t k = 0; k < held_out.size() * 2; ++k) se += std::pow(out.mean.data()[k] - held_out.expert_means[k], 2);
    return se / (held_out.size() * 2);
  };
  const double before = action_mse();
  ImitationOptions options;
  options.learning_rate = 1e-3;
  ImitationUpdater updater(&student, options);
  nn::Adam adam(student.num_params(), options.adam);
  Rng rng(4);
  RolloutBatch batch;
  for (int u = 0; u < kUpdates; ++u) {
    collector.Collect(&env, expert_ref, &expert_ref, false, &noise, kSteps, &batch, &episodes);
    ASSERT_TRUE(ValidateRolloutBatch(batch, true).ok());
    updater.Update(batch, &params, &adam, &rng);
  }
  const double after = action_mse();
  std::printf("imitation: held-out action MSE %.5f -> %.5f\n", before, after);
  EXPECT_GT(before, 10 * kBound);
  EXPECT_LT(after, kBound);
}

}  // namespace
}  // namespace avdrl::rl
