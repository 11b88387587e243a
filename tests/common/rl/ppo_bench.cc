// PPO update throughput: one epoch over a 2,048-sample rollout (8 envs x 256 steps of the paper's
// highway) at minibatch 64 and 256, with 1 and 2 threads, for the baseline and the 1-, 2- and
// 4-head models: gathering, forward, loss, backward, gradient clipping and Adam, as
// PpoUpdater::Update runs them (GAE included, once per iteration). The goal: the 2-head model at
// minibatch 64 under 25 ms per epoch on one core.
//
//   build-nn/bench/avdrl_rl_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include <optional>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/rl/collector.h"
#include "common/rl/minibatch_gradient.h"
#include "common/rl/ppo.h"
#include "common/rl/vector_env.h"
#include "common/sim/params.h"

namespace avdrl::rl {
namespace {

// One core: AVX-512, two FMA units, 2.6 GHz: 166.4 GFLOP/s.
constexpr double kPeakGflops = 166.4;
constexpr int kEnvs = 8;
constexpr int kSteps = 256;

struct Rollout {
  proto::ModelSpec spec;
  std::optional<nn::PolicyNet<float>> net;
  std::vector<float> params;
  RolloutBatch batch;
};

const Rollout& GetRollout(int heads) {
  static std::optional<Rollout> cache[5];
  if (!cache[heads].has_value()) {
    Rollout& r = cache[heads].emplace();
    proto::ModelConfig c;
    c.set_architecture(heads == 0 ? proto::ARCH_MLP : proto::ARCH_EGO_ATTENTION);
    if (heads > 0) c.set_attention_heads(heads);
    r.spec = *nn::MakeModelSpec(c);
    r.net.emplace(*nn::PolicyNet<float>::Create(r.spec));
    r.params = nn::InitialParameters(r.spec, 0);
    proto::SimConfig sim;
    sim.set_lanes_count(3);
    sim.set_policy_frequency_hz(5);
    static const sim::SimParams params = *sim::SimParams::FromProto(sim);
    SimVectorEnv env(&params, kEnvs, 1);
    std::vector<Rng> noise;
    for (int e = 0; e < kEnvs; ++e) noise.emplace_back(e);
    RolloutCollector collector;
    std::vector<sim::FinishedEpisode> episodes;
    collector.Collect(&env, PolicyRef{&*r.net, r.params.data()}, nullptr, false, &noise, kSteps,
                      &r.batch, &episodes);
  }
  return *cache[heads];
}

void BM_PpoEpoch(benchmark::State& state) {
  const int heads = static_cast<int>(state.range(0));
  const int minibatch = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  const Rollout& r = GetRollout(heads);
  PpoOptions options;
  options.num_epochs = 1;
  options.minibatch_size = minibatch;
  options.num_threads = threads;
  PpoUpdater updater(&*r.net, options);
  std::vector<float> params = r.params;
  nn::Adam adam(r.net->num_params(), options.adam);
  Rng rng(1);
  for (auto _ : state) {
    const PpoStats stats = updater.Update(r.batch, 3e-4, &params, &adam, &rng);
    benchmark::DoNotOptimize(stats.policy_loss);
  }
  const double samples = static_cast<double>(state.iterations()) * r.batch.size();
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["GFLOPs"] = benchmark::Counter(
      samples * static_cast<double>(nn::TrainFlopsPerSample(r.spec)) * 1e-9, benchmark::Counter::kIsRate);
  state.counters["peak_frac"] = benchmark::Counter(
      samples * static_cast<double>(nn::TrainFlopsPerSample(r.spec)) * 1e-9 / kPeakGflops,
      benchmark::Counter::kIsRate);
  state.SetLabel(nn::DescribeArchitecture(r.spec));
}

// Training samples/s as the learner computes a minibatch's gradient (forward, loss, backward in
// chunks of 64 samples, over 1 or 2 threads), without the optimiser step.
void BM_MinibatchGradient(benchmark::State& state) {
  const int heads = static_cast<int>(state.range(0));
  const int minibatch = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  const Rollout& r = GetRollout(heads);
  MinibatchGradient gradient(&*r.net, threads);
  std::vector<float> grad;
  const float* obs = r.batch.observations.data();
  for (auto _ : state) {
    gradient.Compute(r.params.data(), obs, minibatch,
                     [](int, int, int, const nn::PolicyOutputs<float>& out, nn::Matrix<float>* d_mean,
                        nn::Matrix<float>* d_value, float*) {
                       *d_mean = out.mean * 0.01f;
                       *d_value = out.value * 0.01f;
                     },
                     &grad);
    benchmark::DoNotOptimize(grad.data());
  }
  const double samples = static_cast<double>(state.iterations()) * minibatch;
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["GFLOPs"] = benchmark::Counter(
      samples * static_cast<double>(nn::TrainFlopsPerSample(r.spec)) * 1e-9, benchmark::Counter::kIsRate);
  state.counters["peak_frac"] = benchmark::Counter(
      samples * static_cast<double>(nn::TrainFlopsPerSample(r.spec)) * 1e-9 / kPeakGflops,
      benchmark::Counter::kIsRate);
  state.SetLabel(nn::DescribeArchitecture(r.spec));
}

BENCHMARK(BM_MinibatchGradient)
    ->ArgNames({"heads", "minibatch", "threads"})
    ->ArgsProduct({{0, 1, 2, 4}, {64, 256}, {1, 2}})
    ->UseRealTime();

BENCHMARK(BM_PpoEpoch)
    ->ArgNames({"heads", "minibatch", "threads"})
    ->ArgsProduct({{0, 1, 2, 4}, {64, 256}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace avdrl::rl

BENCHMARK_MAIN();
