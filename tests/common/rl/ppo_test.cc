#include "common/rl/ppo.h"

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "common/nn/gaussian.h"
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

proto::ModelConfig SmallAttention() {
  proto::ModelConfig c;
  c.set_architecture(proto::ARCH_EGO_ATTENTION);
  c.set_attention_heads(2);
  c.set_feature_size(8);
  c.set_embedding_hidden_size(6);
  c.set_head_hidden_size(5);
  return c;
}

proto::ModelConfig SmallMlp() {
  proto::ModelConfig c;
  c.set_architecture(proto::ARCH_MLP);
  c.set_feature_size(6);
  c.set_mlp_hidden_size(10);
  c.set_head_hidden_size(5);
  return c;
}

proto::ModelConfig Paper(int heads) {
  proto::ModelConfig c;
  c.set_architecture(heads == 0 ? proto::ARCH_MLP : proto::ARCH_EGO_ATTENTION);
  if (heads > 0) c.set_attention_heads(heads);
  return c;
}

// A minibatch around the current policy: actions drawn from it, behaviour log-probs off by up to
// +-0.6 (so some ratios are clipped at 0.2), old values off by up to +-0.6.
PpoMinibatch MakeMinibatch(const nn::PolicyNet<double>& net, const std::vector<double>& params,
                           int n, uint64_t seed) {
  Rng rng(seed);
  PpoMinibatch mb;
  mb.size = n;
  mb.observations = testing::RandomObservations(n, &rng);
  nn::PolicyNetCache<double> cache;
  const std::vector<double> obs(mb.observations.begin(), mb.observations.end());
  net.Forward(params.data(), obs.data(), n, &cache);
  for (int i = 0; i < n; ++i) {
    double a[2];
    for (int d = 0; d < 2; ++d) {
      a[d] = cache.outputs.mean(d, i) + std::exp(cache.outputs.log_std(d)) * rng.Uniform(-1.5, 1.5);
      mb.actions.push_back(static_cast<float>(a[d]));
    }
    const double lp = nn::GaussianLogProb(cache.outputs.mean.col(i).data(), cache.outputs.log_std.data(), a, 2);
    mb.old_log_probs.push_back(static_cast<float>(lp + rng.Uniform(-0.6, 0.6)));
    mb.old_values.push_back(static_cast<float>(cache.outputs.value(0, i) + rng.Uniform(-0.6, 0.6)));
    mb.advantages.push_back(static_cast<float>(rng.Uniform(-2, 2)));
    mb.returns.push_back(static_cast<float>(rng.Uniform(-2, 2)));
  }
  return mb;
}

void CheckPpoLossGradient(const proto::ModelConfig& config, bool all_coordinates, double clip_vf) {
  const proto::ModelSpec spec = *nn::MakeModelSpec(config);
  const nn::PolicyNet<double> net = *nn::PolicyNet<double>::Create(spec);
  std::vector<double> params = nn::InitialParametersDouble(spec, 3);
  Rng rng(8);
  for (double& p : params) p += rng.Uniform(-0.05, 0.05);
  params[net.log_std_offset()] = -0.3;
  params[net.log_std_offset() + 1] = 0.2;
  const PpoMinibatch mb = MakeMinibatch(net, params, 16, 5);
  PpoLossOptions opt;
  opt.clip_range = 0.2;
  opt.clip_range_vf = clip_vf;
  opt.ent_coef = 0.01;
  opt.vf_coef = 0.5;
  std::vector<double> grad(params.size(), 0.0);
  PpoMinibatchLoss(net, params.data(), mb, opt, &grad);
  // The data exercise every branch: clipped and unclipped ratios (and values).
  nn::PolicyNetCache<double> cache;
  const std::vector<double> obs(mb.observations.begin(), mb.observations.end());
  net.Forward(params.data(), obs.data(), mb.size, &cache);
  nn::Matrix<double> dm(2, mb.size), dv(1, mb.size);
  std::vector<double> dls(2, 0.0);
  PpoLossSums sums;
  PpoSampleLoss(opt, 1.0 / mb.size, mb, 0, mb.size, cache.outputs, &dm, &dv, dls.data(), &sums);
  EXPECT_GT(sums.clipped, 0);
  EXPECT_LT(sums.clipped, mb.size);
  auto f = [&](const std::vector<double>& p) { return PpoMinibatchLoss<double>(net, p.data(), mb, opt, nullptr); };
  std::vector<int64_t> idx;
  if (all_coordinates) {
    idx = AllIndices(net.num_params());
  } else {
    for (const proto::TensorInfo& t : spec.tensors()) {
      int64_t size = 1;
      for (int64_t s : t.shape()) size *= s;
      for (int k = 0; k < 5; ++k) idx.push_back(t.offset() + (size * k) / 5);
    }
  }
  CheckGradient("ppo loss " + nn::DescribeArchitecture(spec), f, params, grad, idx);
}

TEST(PpoLossTest, GradientSmallModelsEveryParameter) {
  for (double clip_vf : {0.0, 0.3}) {
    CheckPpoLossGradient(SmallAttention(), true, clip_vf);
    CheckPpoLossGradient(SmallMlp(), true, clip_vf);
  }
}

TEST(PpoLossTest, GradientPaperModelsEveryTensor) {
  CheckPpoLossGradient(Paper(2), false, 0.0);
  CheckPpoLossGradient(Paper(0), false, 0.3);
}

TEST(PpoLossTest, NormalizeAndExplainedVariance) {
  std::vector<float> a = {1, 2, 3, 4};
  NormalizeAdvantages(&a);
  const double std = std::sqrt((2.25 + 0.25 + 0.25 + 2.25) / 3.0);  // unbiased
  EXPECT_NEAR(a[0], -1.5 / (std + 1e-8), 1e-6);
  EXPECT_NEAR(a[3], 1.5 / (std + 1e-8), 1e-6);
  std::vector<float> one = {5};
  NormalizeAdvantages(&one);
  EXPECT_EQ(one[0], 5.0f);  // a single value is left alone (SB3: len > 1)
  EXPECT_NEAR(ExplainedVariance({1, 2, 3}, {1, 2, 3}), 1.0, 1e-12);
  EXPECT_NEAR(ExplainedVariance({0, 0, 0}, {1, 2, 3}), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(ExplainedVariance({1, 2}, {3, 3})));
}

TEST(PpoLossTest, LearningRateSchedules) {
  PpoOptions o;
  o.learning_rate = 1e-3;
  EXPECT_EQ(PpoLearningRate(o, 500, 1000), 1e-3);
  o.learning_rate_schedule = proto::LR_LINEAR;
  EXPECT_NEAR(PpoLearningRate(o, 250, 1000), 0.75e-3, 1e-15);
  EXPECT_EQ(PpoLearningRate(o, 1000, 1000), 0.0);
}

// A rollout of the paper's highway with a model's own policy.
struct HighwayRollout {
  proto::ModelSpec spec;
  std::optional<nn::PolicyNet<float>> net;
  std::vector<float> params;
  RolloutBatch batch;
};

HighwayRollout CollectHighway(int heads, int steps, int envs, uint64_t seed) {
  HighwayRollout r;
  r.spec = *nn::MakeModelSpec(Paper(heads));
  r.net.emplace(*nn::PolicyNet<float>::Create(r.spec));
  r.params = nn::InitialParameters(r.spec, seed);
  proto::SimConfig sim;
  sim.set_lanes_count(3);
  sim.set_policy_frequency_hz(5);
  static const sim::SimParams params = *sim::SimParams::FromProto(sim);
  SimVectorEnv env(&params, envs, seed);
  std::vector<Rng> noise;
  for (int e = 0; e < envs; ++e) noise.emplace_back(100 + e);
  RolloutCollector collector;
  std::vector<sim::FinishedEpisode> episodes;
  collector.Collect(&env, PolicyRef{&*r.net, r.params.data()}, nullptr, false, &noise, steps,
                    &r.batch, &episodes);
  return r;
}

// The reconstruction check of docs/training.md section 12.3: on the first minibatch of the first
// epoch the learner's log-probs equal the collector's bit for bit, so every ratio is exactly 1.
TEST(PpoUpdaterTest, RatioIsExactlyOneOnTheFirstMinibatch) {
  for (int heads : {0, 2}) {
    for (int threads : {1, 2}) {
      HighwayRollout r = CollectHighway(heads, 32, 4, 7);
      ASSERT_TRUE(ValidateRolloutBatch(r.batch, false).ok());
      PpoOptions options;
      options.num_threads = threads;
      options.num_epochs = 2;
      PpoUpdater updater(&*r.net, options);
      nn::Adam adam(r.net->num_params(), options.adam);
      Rng rng(1);
      const PpoStats stats = updater.Update(r.batch, 3e-4, &r.params, &adam, &rng);
      EXPECT_EQ(stats.first_minibatch_max_abs_ratio_deviation, 0.0) << heads << " " << threads;
      EXPECT_EQ(stats.minibatches, 2 * 128 / 64);
      EXPECT_GT(stats.approx_kl, 0.0);  // later minibatches did move the policy
      EXPECT_EQ(adam.step(), 4);
      // With other parameters the ratios are no longer 1.
      HighwayRollout r2 = CollectHighway(heads, 32, 4, 7);
      for (float& p : r2.params) p *= 1.01f;
      PpoUpdater updater2(&*r2.net, options);
      nn::Adam adam2(r2.net->num_params(), options.adam);
      Rng rng2(1);
      EXPECT_GT(updater2.Update(r2.batch, 3e-4, &r2.params, &adam2, &rng2)
                    .first_minibatch_max_abs_ratio_deviation,
                0.0);
    }
  }
}

// A poisoned batch (finite but absurd values: 3e38 overflows the advantages) never reaches the
// parameters: the minibatches whose loss or gradient is not finite are skipped and counted, every
// parameter stays finite, and an ordinary batch afterwards trains as usual.
TEST(PpoUpdaterTest, NonFiniteMinibatchesAreSkippedNotStepped) {
  HighwayRollout r = CollectHighway(0, 32, 4, 7);
  PpoOptions options;
  options.num_epochs = 1;
  PpoUpdater updater(&*r.net, options);
  nn::Adam adam(r.net->num_params(), options.adam);
  Rng rng(1);
  rl::RolloutBatch poisoned = r.batch;
  for (float& v : poisoned.values) v = 3e38f;
  for (float& x : poisoned.rewards) x = 3e38f;
  const std::vector<float> before = r.params;
  const PpoStats bad = updater.Update(poisoned, 3e-4, &r.params, &adam, &rng);
  EXPECT_EQ(bad.minibatches, 2);
  EXPECT_EQ(bad.skipped_steps, 2);
  EXPECT_EQ(adam.step(), 0);
  EXPECT_EQ(r.params, before);
  const PpoStats good = updater.Update(r.batch, 3e-4, &r.params, &adam, &rng);
  EXPECT_EQ(good.skipped_steps, 0);
  EXPECT_EQ(adam.step(), 2);
  for (float p : r.params) ASSERT_TRUE(std::isfinite(p));
  EXPECT_NE(r.params, before);
}

// The same inputs give bit-identical parameters; one and two threads agree closely (their
// gradient sums are rounded in different orders).
TEST(PpoUpdaterTest, DeterministicAndThreadCountsAgree) {
  std::vector<std::vector<float>> results;
  for (int threads : {1, 1, 2, 2}) {
    HighwayRollout r = CollectHighway(2, 32, 4, 11);
    PpoOptions options;
    options.num_threads = threads;
    options.num_epochs = 3;
    PpoUpdater updater(&*r.net, options);
    nn::Adam adam(r.net->num_params(), options.adam);
    Rng rng(2);
    updater.Update(r.batch, 3e-4, &r.params, &adam, &rng);
    results.push_back(r.params);
  }
  EXPECT_EQ(results[0], results[1]);
  EXPECT_EQ(results[2], results[3]);
  double diff = 0, moved = 0;
  const std::vector<float> init = nn::InitialParameters(*nn::MakeModelSpec(Paper(2)), 11);
  for (size_t k = 0; k < results[0].size(); ++k) {
    diff = std::max(diff, std::abs(double(results[0][k]) - results[2][k]));
    moved = std::max(moved, std::abs(double(results[0][k]) - init[k]));
  }
  EXPECT_GT(moved, 1e-4);
  EXPECT_LT(diff, 1e-2 * moved);
}

TEST(PpoUpdaterTest, TargetKlStopsEarly) {
  HighwayRollout r = CollectHighway(0, 32, 4, 3);
  PpoOptions options;
  options.target_kl = 1e-7;
  PpoUpdater updater(&*r.net, options);
  nn::Adam adam(r.net->num_params(), options.adam);
  Rng rng(2);
  const PpoStats stats = updater.Update(r.batch, 3e-3, &r.params, &adam, &rng);
  EXPECT_TRUE(stats.early_stopped);
  EXPECT_EQ(stats.epochs, 1);
  EXPECT_EQ(adam.step(), stats.minibatches - 1);  // the stopping minibatch takes no step
  EXPECT_LT(stats.minibatches, 128 / 64 + 1);
}

}  // namespace
}  // namespace avdrl::rl
