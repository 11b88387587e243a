// Wire costs of the service: serialising and parsing trajectory chunks (per transition), bytes per
// transition on the wire, the size of a weights broadcast and its PUB -> SUB latency on loopback.
//   build/bench/service_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <chrono>
#include <thread>

#include "benchmark/benchmark.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "proto/wire.pb.h"

namespace avdrl {
namespace {

proto::TrajectoryChunk MakeChunk(int steps, int envs) {
  proto::TrajectoryChunk c;
  c.set_protocol(service::kProtocolVersion);
  c.set_num_steps(steps);
  c.set_num_envs(envs);
  const int te = steps * envs;
  for (int i = 0; i < te * 35; ++i) c.add_observations(0.001f * static_cast<float>(i % 997));
  for (int i = 0; i < te * 2; ++i) c.add_actions(0.1f);
  for (int i = 0; i < te; ++i) {
    c.add_log_probs(-1.3f);
    c.add_values(2.5f);
    c.add_rewards(0.7f);
    c.add_truncation_values(0.0f);
  }
  c.set_terminated(std::string(te, '\0'));
  c.set_truncated(std::string(te, '\0'));
  for (int i = 0; i < envs; ++i) c.add_last_values(1.0f);
  return c;
}

void BM_ChunkSerialize(benchmark::State& state) {
  const proto::TrajectoryChunk c = MakeChunk(64, static_cast<int>(state.range(0)));
  std::string bytes;
  for (auto _ : state) {
    bytes.clear();
    c.SerializeToString(&bytes);
    benchmark::DoNotOptimize(bytes.data());
  }
  const double transitions = 64.0 * static_cast<double>(state.range(0));
  state.counters["bytes/transition"] = static_cast<double>(bytes.size()) / transitions;
  state.counters["ns/transition"] = benchmark::Counter(
      transitions * static_cast<double>(state.iterations()),
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_ChunkSerialize)->Arg(4)->Arg(8)->Arg(16);

void BM_ChunkParse(benchmark::State& state) {
  const std::string bytes = MakeChunk(64, static_cast<int>(state.range(0))).SerializeAsString();
  proto::TrajectoryChunk c;
  for (auto _ : state) {
    c.ParseFromString(bytes);
    benchmark::DoNotOptimize(c.observations().data());
  }
  const double transitions = 64.0 * static_cast<double>(state.range(0));
  state.counters["ns/transition"] = benchmark::Counter(
      transitions * static_cast<double>(state.iterations()),
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_ChunkParse)->Arg(4)->Arg(8)->Arg(16);

proto::PolicyWeights MakeWeights() {
  proto::ModelConfig mc;  // the paper's 2-head model
  proto::PolicyWeights w;
  w.set_protocol(service::kProtocolVersion);
  const proto::ModelSpec spec = *nn::MakeModelSpec(mc);
  *w.mutable_policy()->mutable_spec() = spec;
  const std::vector<float> params = nn::InitialParameters(spec, 1);
  w.mutable_policy()->mutable_parameters()->Assign(params.begin(), params.end());
  return w;
}

void BM_WeightsSerialize(benchmark::State& state) {
  const proto::PolicyWeights w = MakeWeights();
  std::string bytes;
  for (auto _ : state) {
    bytes.clear();
    w.SerializeToString(&bytes);
    benchmark::DoNotOptimize(bytes.data());
  }
  state.counters["bytes"] = static_cast<double>(bytes.size());
}
BENCHMARK(BM_WeightsSerialize);

// One weights message from PUB to a SUB (CONFLATE, as the actors use) over TCP loopback, including
// serialisation and parsing.
void BM_WeightsBroadcastLatency(benchmark::State& state) {
  zmq::context_t ctx;
  zmq::socket_t pub(ctx, zmq::socket_type::pub), sub(ctx, zmq::socket_type::sub);
  service::SetLinger(pub, std::chrono::milliseconds(0));
  service::SetLinger(sub, std::chrono::milliseconds(0));
  pub.bind("tcp://127.0.0.1:*");
  sub.set(zmq::sockopt::conflate, 1);
  sub.set(zmq::sockopt::subscribe, "");
  sub.connect("tcp://127.0.0.1:" + std::to_string(service::BoundPort(pub)));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  proto::PolicyWeights w = MakeWeights();
  proto::PolicyWeights got;
  int64_t v = 0;
  for (auto _ : state) {
    w.set_version(++v);
    zmq::message_t msg = service::ToMessage(w);
    pub.send(msg, zmq::send_flags::none);
    while (true) {
      zmq::message_t in;
      if (!sub.recv(in, zmq::recv_flags::none)) continue;
      got.ParseFromArray(in.data(), static_cast<int>(in.size()));
      if (got.version() == v) break;
    }
  }
  state.counters["bytes"] = static_cast<double>(w.ByteSizeLong());
}
BENCHMARK(BM_WeightsBroadcastLatency)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace avdrl

BENCHMARK_MAIN();
