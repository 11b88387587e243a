// Policy-network throughput: inference at batch 1, 16 and 256, and training forward + backward at
// minibatch 64 and 256, for the baseline and the 1-, 2- and 4-head ego-attention models. Counters:
// items_per_second = samples/s, GFLOPs = achieved GFLOP/s (model FLOPs from
// ForwardFlopsPerSample / TrainFlopsPerSample), peak_frac = that over one core's fp32 peak.
//
//   build-nn/bench/avdrl_nn_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include <string>
#include <vector>

#include "benchmark/benchmark.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/nn/policy_net.h"
#include "common/util/rng.h"

namespace avdrl::nn {
namespace {

// One core: AVX-512, two FMA units, 2.6 GHz: 2 x 16 lanes x 2 flops x 2.6e9 = 166.4 GFLOP/s.
constexpr double kPeakGflops = 166.4;

proto::ModelSpec Spec(int heads) {
  proto::ModelConfig c;
  c.set_architecture(heads == 0 ? proto::ARCH_MLP : proto::ARCH_EGO_ATTENTION);
  if (heads > 0) c.set_attention_heads(heads);
  return *MakeModelSpec(c);
}

std::vector<float> Observations(int batch) {
  Rng rng(1);
  std::vector<float> obs(static_cast<size_t>(batch) * kObservationSize, 0.0f);
  for (int b = 0; b < batch; ++b) {
    for (int j = 0; j < kObservationRows; ++j) {
      if (j > 0 && rng.Uniform01() < 0.3) continue;
      float* row = obs.data() + b * kObservationSize + j * kObservationColumns;
      row[0] = 1.0f;
      for (int k = 1; k < kObservationColumns; ++k) row[k] = static_cast<float>(rng.Uniform(-1, 1));
    }
  }
  return obs;
}

void SetCounters(benchmark::State& state, int64_t flops_per_sample, int batch) {
  const double samples = static_cast<double>(state.iterations()) * batch;
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["GFLOPs"] =
      benchmark::Counter(samples * static_cast<double>(flops_per_sample) * 1e-9, benchmark::Counter::kIsRate);
  state.counters["peak_frac"] = benchmark::Counter(
      samples * static_cast<double>(flops_per_sample) * 1e-9 / kPeakGflops, benchmark::Counter::kIsRate);
  state.counters["flops_per_sample"] = static_cast<double>(flops_per_sample);
}

void BM_Infer(benchmark::State& state) {
  const int heads = static_cast<int>(state.range(0));
  const int batch = static_cast<int>(state.range(1));
  const proto::ModelSpec spec = Spec(heads);
  const PolicyNet<float> net = *PolicyNet<float>::Create(spec);
  const std::vector<float> params = InitialParameters(spec, 0);
  const std::vector<float> obs = Observations(batch);
  InferenceWorkspace<float> ws;
  PolicyOutputs<float> out;
  for (auto _ : state) {
    net.Infer(params.data(), obs.data(), batch, &ws, &out);
    benchmark::DoNotOptimize(out.mean.data());
  }
  SetCounters(state, ForwardFlopsPerSample(spec), batch);
  state.SetLabel(DescribeArchitecture(spec));
}

void BM_Train(benchmark::State& state) {
  const int heads = static_cast<int>(state.range(0));
  const int batch = static_cast<int>(state.range(1));
  const proto::ModelSpec spec = Spec(heads);
  const PolicyNet<float> net = *PolicyNet<float>::Create(spec);
  const std::vector<float> params = InitialParameters(spec, 0);
  const std::vector<float> obs = Observations(batch);
  std::vector<float> grad(params.size(), 0.0f);
  PolicyNetCache<float> cache;
  const Matrix<float> d_mean = Matrix<float>::Constant(kActionDim, batch, 0.01f);
  const Matrix<float> d_value = Matrix<float>::Constant(1, batch, 0.01f);
  for (auto _ : state) {
    net.Forward(params.data(), obs.data(), batch, &cache);
    net.Backward(params.data(), d_mean, d_value, &cache, grad.data());
    benchmark::DoNotOptimize(grad.data());
  }
  SetCounters(state, TrainFlopsPerSample(spec), batch);
  state.SetLabel(DescribeArchitecture(spec));
}

// heads 0 = the MLP baseline.
BENCHMARK(BM_Infer)->ArgNames({"heads", "batch"})->ArgsProduct({{0, 1, 2, 4}, {1, 16, 256}});
BENCHMARK(BM_Train)->ArgNames({"heads", "batch"})->ArgsProduct({{0, 1, 2, 4}, {64, 256}});

}  // namespace
}  // namespace avdrl::nn

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::AddCustomContext("fp32_peak_gflops_one_core", std::to_string(avdrl::nn::kPeakGflops));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
