#include "common/rl/imitation.h"

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/rl/collector.h"
#include "common/rl/vector_env.h"
#include "common/sim/params.h"
#include "gtest/gtest.h"
#include "tests/common/nn/grad_check.h"
#include "tests/common/nn/test_util.h"

namespace avdrl::rl {
namespace {

using testing::AllIndices;
using testing::CheckGradient;

proto::ModelConfig Config(proto::Architecture arch, int heads, bool small) {
  proto::ModelConfig c;
  c.set_architecture(arch);
  c.set_attention_heads(heads);
  if (small) {
    c.set_feature_size(8);
    c.set_embedding_hidden_size(6);
    c.set_mlp_hidden_size(10);
    c.set_head_hidden_size(5);
  }
  return c;
}

void CheckImitationGradient(const proto::ModelConfig& config, bool all_coordinates) {
  const proto::ModelSpec spec = *nn::MakeModelSpec(config);
  const nn::PolicyNet<double> net = *nn::PolicyNet<double>::Create(spec);
  std::vector<double> params = nn::InitialParametersDouble(spec, 4);
  sim::Rng rng(6);
  for (double& p : params) p += rng.Uniform(-0.05, 0.05);
  ImitationMinibatch mb;
  mb.size = 12;
  mb.observations = testing::RandomObservations(mb.size, &rng);
  for (int i = 0; i < mb.size; ++i) {
    mb.expert_means.push_back(static_cast<float>(rng.Uniform(-1, 1)));
    mb.expert_means.push_back(static_cast<float>(rng.Uniform(-1, 1)));
    mb.expert_values.push_back(static_cast<float>(rng.Uniform(-3, 3)));
  }
  std::vector<double> grad(params.size(), 0.0);
  ImitationMinibatchLoss<double>(net, params.data(), mb, 0.7, 1.3, &grad);
  auto f = [&](const std::vector<double>& p) {
    return ImitationMinibatchLoss<double>(net, p.data(), mb, 0.7, 1.3, nullptr);
  };
  std::vector<int64_t> idx;
  if (all_coordinates) {
    idx = AllIndices(net.log_std_offset());
  } else {
    for (const proto::TensorInfo& t : spec.tensors()) {
      if (t.role() == proto::ROLE_LOG_STD) continue;
      int64_t size = 1;
      for (int64_t s : t.shape()) size *= s;
      for (int k = 0; k < 5; ++k) idx.push_back(t.offset() + (size * k) / 5);
    }
  }
  CheckGradient("imitation loss " + nn::DescribeArchitecture(spec), f, params, grad, idx);
  // log_std does not enter the imitation loss.
  for (int64_t k = net.log_std_offset(); k < net.num_params(); ++k) EXPECT_EQ(grad[k], 0.0);
}

TEST(ImitationLossTest, GradientSmallModelsEveryParameter) {
  CheckImitationGradient(Config(proto::ARCH_EGO_ATTENTION, 2, true), true);
  CheckImitationGradient(Config(proto::ARCH_MLP, 0, true), true);
}

TEST(ImitationLossTest, GradientPaperModelEveryTensor) {
  CheckImitationGradient(Config(proto::ARCH_EGO_ATTENTION, 2, false), false);
}

TEST(ImitationLossTest, Value) {
  const proto::ModelSpec spec = *nn::MakeModelSpec(Config(proto::ARCH_MLP, 0, true));
  const nn::PolicyNet<double> net = *nn::PolicyNet<double>::Create(spec);
  const std::vector<double> params = nn::InitialParametersDouble(spec, 4);
  sim::Rng rng(1);
  ImitationMinibatch mb;
  mb.size = 3;
  mb.observations = testing::RandomObservations(3, &rng);
  mb.expert_means = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
  mb.expert_values = {1, 2, 3};
  nn::PolicyNetCache<double> cache;
  const std::vector<double> obs(mb.observations.begin(), mb.observations.end());
  net.Forward(params.data(), obs.data(), 3, &cache);
  double a = 0, v = 0;
  for (int i = 0; i < 3; ++i) {
    for (int d = 0; d < 2; ++d) a += std::pow(cache.outputs.mean(d, i) - double(mb.expert_means[2 * i + d]), 2);
    v += std::pow(cache.outputs.value(0, i) - double(mb.expert_values[i]), 2);
  }
  EXPECT_NEAR(ImitationMinibatchLoss<double>(net, params.data(), mb, 2.0, 3.0, nullptr),
              2.0 * a / 6 + 3.0 * v / 3, 1e-6);
}

// The 2-head student imitates a baseline expert on the paper's highway: the mean squared error
// between their action means on fresh observations falls from the initial value (about 0.1)
// below kBound after kUpdates imitation updates of 8 envs x 128 steps.
TEST(ImitationLearningTest, StudentActionErrorFallsBelowBound) {
  constexpr double kBound = 0.005;
  constexpr int kUpdates = 8;
  constexpr int kEnvs = 8, kSteps = 128;
  const proto::ModelSpec expert_spec = *nn::MakeModelSpec(Config(proto::ARCH_MLP, 0, false));
  const nn::PolicyNet<float> expert = *nn::PolicyNet<float>::Create(expert_spec);
  std::vector<float> expert_params = nn::InitialParameters(expert_spec, 21);
  // A decisive expert: its action head scaled up from the init's 0.01 gain, a small log_std.
  const proto::TensorInfo* out_w = nn::FindTensor(expert_spec, "policy.out.weight");
  for (int64_t k = 0; k < out_w->shape(0) * out_w->shape(1); ++k) expert_params[out_w->offset() + k] *= 150;
  expert_params[expert.log_std_offset()] = -1.5f;
  expert_params[expert.log_std_offset() + 1] = -1.5f;

  const proto::ModelSpec spec = *nn::MakeModelSpec(Config(proto::ARCH_EGO_ATTENTION, 2, false));
  const nn::PolicyNet<float> student = *nn::PolicyNet<float>::Create(spec);
  std::vector<float> params = nn::InitialParameters(spec, 22);

  proto::SimConfig sim_config;
  sim_config.set_lanes_count(3);
  sim_config.set_policy_frequency_hz(5);
  const sim::SimParams sim_params = *sim::SimParams::FromProto(sim_config);
  SimVectorEnv env(&sim_params, kEnvs, 1);
  SimVectorEnv held_out_env(&sim_params, kEnvs, 999);
  std::vector<sim::Rng> noise;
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
  sim::Rng rng(4);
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
