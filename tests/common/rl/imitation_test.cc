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
  Rng rng(6);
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
  Rng rng(1);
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

}  // namespace
}  // namespace avdrl::rl
