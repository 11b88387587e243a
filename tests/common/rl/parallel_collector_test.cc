// ParallelCollector against the oracle it must equal: one RolloutCollector over one SimVectorEnv
// of all the copies, bit for bit, for 1, 2, 3 and more threads than copies, with and without
// imitation labels, over consecutive collections (episodes that span them).
#include "common/rl/parallel_collector.h"

#include <cstring>
#include <vector>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/rl/seeds.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

template <typename T>
bool SameBits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void ExpectSameBatch(const RolloutBatch& a, const RolloutBatch& b, const std::string& what) {
  EXPECT_EQ(a.num_steps, b.num_steps) << what;
  EXPECT_EQ(a.num_envs, b.num_envs) << what;
  EXPECT_TRUE(SameBits(a.observations, b.observations)) << what << ": observations";
  EXPECT_TRUE(SameBits(a.actions, b.actions)) << what << ": actions";
  EXPECT_TRUE(SameBits(a.log_probs, b.log_probs)) << what << ": log_probs";
  EXPECT_TRUE(SameBits(a.values, b.values)) << what << ": values";
  EXPECT_TRUE(SameBits(a.rewards, b.rewards)) << what << ": rewards";
  EXPECT_TRUE(SameBits(a.terminated, b.terminated)) << what << ": terminated";
  EXPECT_TRUE(SameBits(a.truncated, b.truncated)) << what << ": truncated";
  EXPECT_TRUE(SameBits(a.final_values, b.final_values)) << what << ": final_values";
  EXPECT_TRUE(SameBits(a.last_values, b.last_values)) << what << ": last_values";
  EXPECT_TRUE(SameBits(a.expert_means, b.expert_means)) << what << ": expert_means";
  EXPECT_TRUE(SameBits(a.expert_values, b.expert_values)) << what << ": expert_values";
}

struct Net {
  proto::ModelSpec spec;
  std::optional<nn::PolicyNet<float>> net;
  std::vector<float> params;
  Net(proto::Architecture arch, uint64_t seed) {
    proto::ModelConfig c;
    c.set_architecture(arch);
    c.set_attention_heads(2);
    spec = *nn::MakeModelSpec(c);
    net.emplace(*nn::PolicyNet<float>::Create(spec));
    params = nn::InitialParameters(spec, seed);
  }
  PolicyRef ref() const { return PolicyRef{&*net, params.data()}; }
};

sim::SimParams SmallSim() {
  proto::SimConfig c;
  c.set_vehicles_count(12);
  c.set_duration_s(6);  // 30 policy steps: episodes end inside and across collections
  return *sim::SimParams::FromProto(c);
}

TEST(ParallelCollectorTest, EqualsOneCollectorOverAllCopiesForAnyThreadCount) {
  const sim::SimParams params = SmallSim();
  const Net acting(proto::ARCH_EGO_ATTENTION, 5);
  const Net expert(proto::ARCH_MLP, 9);
  const int envs = 5, steps = 24;
  const uint64_t seed = 11, seed_base = EnvSeedBase(seed);
  for (const bool label : {false, true}) {
    // The oracle.
    SimVectorEnv one_env(&params, envs, seed_base);
    RolloutCollector one;
    std::vector<Rng> one_noise;
    for (int e = 0; e < envs; ++e) one_noise.emplace_back(ActionNoiseSeed(seed, e));
    std::vector<RolloutBatch> want(3);
    std::vector<std::vector<sim::FinishedEpisode>> want_episodes(3);
    const PolicyRef expert_ref = expert.ref();
    for (int c = 0; c < 3; ++c) {
      one.Collect(&one_env, acting.ref(), label ? &expert_ref : nullptr, false, &one_noise, steps, &want[c],
                  &want_episodes[c]);
    }
    ASSERT_GT(want_episodes[1].size() + want_episodes[2].size(), 3u);
    for (const int threads : {1, 2, 3, 8}) {
      const std::string what = "threads " + std::to_string(threads) + (label ? ", labels" : "");
      ParallelCollector pc(&params, envs, seed_base, threads);
      EXPECT_EQ(pc.num_threads(), std::min(threads, envs));
      std::vector<Rng> noise;
      for (int e = 0; e < envs; ++e) noise.emplace_back(ActionNoiseSeed(seed, e));
      for (int c = 0; c < 3; ++c) {
        RolloutBatch got;
        std::vector<sim::FinishedEpisode> episodes;
        pc.Collect(acting.ref(), label ? &expert_ref : nullptr, false, &noise, steps, &got, &episodes);
        ExpectSameBatch(want[c], got, what + ", collection " + std::to_string(c));
        ASSERT_EQ(episodes.size(), want_episodes[c].size()) << what;
        for (size_t k = 0; k < episodes.size(); ++k) {
          EXPECT_EQ(episodes[k].env, want_episodes[c][k].env) << what << ", episode " << k;
          EXPECT_EQ(episodes[k].stats.episode_return, want_episodes[c][k].stats.episode_return) << what;
          EXPECT_EQ(episodes[k].stats.length, want_episodes[c][k].stats.length) << what;
        }
      }
      // The noise generators went on where the oracle's did.
      for (int e = 0; e < envs; ++e) EXPECT_EQ(noise[e].Uniform01(), Rng(one_noise[e]).Uniform01()) << what;
    }
  }
}

TEST(ParallelCollectorTest, DeterministicNeedsNoNoise) {
  const sim::SimParams params = SmallSim();
  const Net acting(proto::ARCH_MLP, 2);
  SimVectorEnv one_env(&params, 3, 40);
  RolloutCollector one;
  RolloutBatch want, got;
  std::vector<sim::FinishedEpisode> a, b;
  one.Collect(&one_env, acting.ref(), nullptr, true, nullptr, 10, &want, &a);
  ParallelCollector pc(&params, 3, 40, 2);
  pc.Collect(acting.ref(), nullptr, true, nullptr, 10, &got, &b);
  ExpectSameBatch(want, got, "deterministic");
}

}  // namespace
}  // namespace avdrl::rl
