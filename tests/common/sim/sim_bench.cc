// Simulator throughput: sub-steps/s of a 51-vehicle, 3-lane traffic scene on one core, policy
// steps/s of the paper preset, and vectorised env steps/s at E = 1, 16, 64.
//   build/bench/sim_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <vector>

#include "benchmark/benchmark.h"
#include "common/sim/env.h"
#include "common/sim/spawn.h"
#include "common/sim/vec_env.h"

namespace avdrl::sim {
namespace {

SimParams Preset(int lanes, int vehicles) {
  proto::SimConfig c;
  c.set_lanes_count(lanes);
  c.set_vehicles_count(vehicles);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  return *SimParams::FromProto(c);
}

void BM_TrafficSubSteps(benchmark::State& state) {
  const int vehicles = static_cast<int>(state.range(0));
  const SimParams p = Preset(3, vehicles - 1);
  Rng rng(1);
  Traffic t;
  int64_t n = 0;
  for (auto _ : state) {
    if (n % 600 == 0) {  // a fresh scene every 40 s of simulated time
      state.PauseTiming();
      SpawnHighway(p, &rng, &t);
      t.mutable_vehicles()[0].kind = VehicleKind::kIdm;
      t.mutable_vehicles()[0].target_speed_mps = 25;
      t.mutable_vehicles()[0].target_lane = t.vehicles()[0].lane;
      t.Reindex();
      state.ResumeTiming();
    }
    t.Act(p);
    t.Step(p, p.dt_s);
    ++n;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["sub-steps/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                     benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TrafficSubSteps)->Arg(21)->Arg(51)->Arg(101);

void BM_PaperPresetPolicySteps(benchmark::State& state) {
  const SimParams p = Preset(3, 50);
  HighwayEnv env(&p);
  env.Reset(1);
  float obs[kObsSize];
  for (auto _ : state) {
    const StepResult r = env.Step({0.1, 0.0});
    env.Observe(obs);
    benchmark::DoNotOptimize(obs);
    if (r.terminated || r.truncated) env.ResetNext();
  }
  state.counters["policy-steps/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                        benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PaperPresetPolicySteps);

void BM_VecEnvSteps(benchmark::State& state) {
  const int e = static_cast<int>(state.range(0));
  const SimParams p = Preset(3, 50);
  VecEnv vec(&p, e, 1);
  std::vector<float> actions(2 * e, 0.1f), rewards(e);
  std::vector<uint8_t> term(e), trunc(e);
  for (auto _ : state) {
    vec.Step(actions.data(), rewards.data(), term.data(), trunc.data());
    benchmark::DoNotOptimize(vec.observations());
  }
  state.counters["env-steps/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * e,
                                                     benchmark::Counter::kIsRate);
}
BENCHMARK(BM_VecEnvSteps)->Arg(1)->Arg(16)->Arg(64);

}  // namespace
}  // namespace avdrl::sim

BENCHMARK_MAIN();
