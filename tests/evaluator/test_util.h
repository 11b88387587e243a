// Helpers for the evaluator tests: small checkpoints, a fake learner control socket (ROUTER on
// tcp://127.0.0.1:*), hand-built traces, and temporary folders.
#ifndef AVDRL_TESTS_EVALUATOR_TEST_UTIL_H_
#define AVDRL_TESTS_EVALUATOR_TEST_UTIL_H_

#include <atomic>
#include <filesystem>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "common/sim/observation.h"
#include "gtest/gtest.h"
#include "proto/checkpoint.pb.h"
#include "proto/eval.pb.h"
#include "zmq.hpp"

namespace avdrl::evaluator::test {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// A short, light scene: 3 lanes, 15 vehicles, 5 Hz policy, `duration_s` episodes.
inline proto::SimConfig SmallSim(double duration_s = 4) {
  proto::SimConfig s;
  s.set_lanes_count(3);
  s.set_vehicles_count(15);
  s.set_vehicles_density(1);
  s.set_simulation_frequency_hz(15);
  s.set_policy_frequency_hz(5);
  s.set_duration_s(duration_s);
  s.set_offroad_terminal(true);
  return s;
}

// A small model: `heads` > 0 for ego-attention, 0 for the MLP baseline.
inline proto::ModelConfig SmallModel(int heads) {
  proto::ModelConfig m;
  m.set_architecture(heads > 0 ? proto::ARCH_EGO_ATTENTION : proto::ARCH_MLP);
  m.set_attention_heads(heads > 0 ? heads : 2);
  m.set_feature_size(16);
  m.set_embedding_hidden_size(16);
  m.set_mlp_hidden_size(32);
  m.set_head_hidden_layers(1);
  m.set_head_hidden_size(16);
  return m;
}

// A checkpoint with freshly initialised parameters (seeded) and `version`.
inline proto::Checkpoint MakeCheckpoint(int heads, uint64_t seed = 1, int64_t version = 7,
                                        proto::SimConfig sim = SmallSim()) {
  proto::Checkpoint c;
  *c.mutable_config()->mutable_sim() = sim;
  *c.mutable_config()->mutable_model() = SmallModel(heads);
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(SmallModel(heads));
  EXPECT_TRUE(spec.ok()) << spec.status();
  *c.mutable_spec() = *spec;
  const std::vector<float> p = nn::InitialParameters(*spec, seed);
  c.mutable_parameters()->Add(p.begin(), p.end());
  c.mutable_counters()->set_policy_version(version);
  c.mutable_counters()->set_env_steps(1000 * version);
  c.mutable_counters()->set_phase(proto::PHASE_PPO);
  return c;
}

// A fresh folder under the test temporary directory.
inline std::string TempDir(const std::string& name) {
  const std::filesystem::path p =
      std::filesystem::path(::testing::TempDir()) /
      absl::StrCat("avdrl_eval_", ::testing::UnitTest::GetInstance()->current_test_info()->name(),
                   "_", name);
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

// A learner control socket stand-in: a ROUTER bound to tcp://127.0.0.1:* answering each request
// with handler(request); std::nullopt means "stay silent". Stops (and joins) in the destructor.
class FakeLearner {
 public:
  using Handler = std::function<std::optional<proto::Envelope>(const proto::Envelope&)>;

  explicit FakeLearner(Handler handler) : handler_(std::move(handler)), socket_(context_, zmq::socket_type::router) {
    service::SetLinger(socket_, std::chrono::milliseconds(0));
    socket_.bind("tcp://127.0.0.1:*");
    endpoint_ = absl::StrCat("tcp://127.0.0.1:", service::BoundPort(socket_));
    thread_ = std::thread([this] { Loop(); });
  }
  ~FakeLearner() {
    stop_ = true;
    thread_.join();
  }

  const std::string& endpoint() const { return endpoint_; }
  int requests() const { return requests_.load(); }

 private:
  void Loop() {
    while (!stop_) {
      zmq::pollitem_t item{static_cast<void*>(socket_), 0, ZMQ_POLLIN, 0};
      zmq::poll(&item, 1, std::chrono::milliseconds(20));
      if (!(item.revents & ZMQ_POLLIN)) continue;
      zmq::message_t identity, payload;
      if (!socket_.recv(identity, zmq::recv_flags::dontwait)) continue;
      if (!socket_.recv(payload, zmq::recv_flags::dontwait)) continue;
      ++requests_;
      absl::StatusOr<proto::Envelope> req = service::ParseEnvelope(payload.data(), payload.size());
      if (!req.ok()) continue;
      std::optional<proto::Envelope> reply = handler_(*req);
      if (!reply) continue;
      reply->set_protocol(service::kProtocolVersion);
      reply->set_request_id(req->request_id());
      socket_.send(identity, zmq::send_flags::sndmore);
      socket_.send(service::ToMessage(*reply), zmq::send_flags::none);
    }
  }

  Handler handler_;
  zmq::context_t context_;
  zmq::socket_t socket_;
  std::string endpoint_;
  std::atomic<bool> stop_{false};
  std::atomic<int> requests_{0};
  std::thread thread_;
};

// A free TCP port on 127.0.0.1 (bound once, then released): nothing listens there afterwards.
inline int FreePort() {
  zmq::context_t ctx;
  zmq::socket_t s(ctx, zmq::socket_type::router);
  service::SetLinger(s, std::chrono::milliseconds(0));
  s.bind("tcp://127.0.0.1:*");
  const int port = service::BoundPort(s);
  s.close();
  return port;
}

// ---- Hand-built traces ---------------------------------------------------------------------------

// A step with the ego at (x, lane * 4) moving at vx, all neighbour slots absent, the after-step
// TTC `ttc_s`, and `heads` heads of attention all on the ego.
inline proto::TraceStep MakeStep(int t, double dt_s, double x_m, double vx_mps, int lane,
                                 double ttc_s, int heads, double reward = 0.5) {
  proto::TraceStep s;
  s.set_step(t);
  s.set_time_s(t * dt_s);
  proto::EgoState* e = s.mutable_ego();
  e->set_x_m(x_m);
  e->set_y_m(4.0 * lane);
  e->set_speed_mps(vx_mps);
  e->set_vx_mps(vx_mps);
  e->set_lane(lane);
  e->set_on_road(true);
  for (int j = 0; j < sim::kObsRows; ++j) {
    proto::SlotState* slot = s.add_slots();
    slot->set_present(j == 0);
    slot->set_vehicle(j == 0 ? 0 : -1);
    slot->set_ttc_s(kInf);
  }
  for (int h = 0; h < heads; ++h) {
    for (int j = 0; j < sim::kObsRows; ++j) s.add_attention(j == 0 ? 1.0f : 0.0f);
  }
  for (int i = 0; i < sim::kObsSize; ++i) s.add_observation(0);
  s.set_reward(reward);
  s.set_ttc_s(ttc_s);
  return s;
}

// Puts a vehicle in `slot` of step s at distance `distance_m` (straight ahead or behind) with the
// given attention weight in every head; the ego keeps the rest of the weight.
inline void SetSlot(proto::TraceStep* s, int slot, double distance_m, float weight, int heads) {
  proto::SlotState* o = s->mutable_slots(slot);
  o->set_present(true);
  o->set_vehicle(slot);
  const bool ahead = slot % 2 == 1;
  o->set_dx_m(ahead ? distance_m : -distance_m);
  o->set_distance_m(distance_m);
  for (int h = 0; h < heads; ++h) {
    float* a = s->mutable_attention()->mutable_data() + h * sim::kObsRows;
    a[0] -= weight;
    a[slot] = weight;
  }
}

// The trace header for hand-built traces: 3 lanes, 5 Hz, 200 m perception.
inline proto::TraceHeader MakeHeader(int heads, double dt_s = 0.2) {
  proto::TraceHeader h;
  h.set_magic("avdrl-trace");
  h.set_format_version(proto::TRACE_FORMAT_CURRENT);
  *h.mutable_sim() = SmallSim();
  h.set_attention_heads(heads);
  for (const char* n : sim::kSlotNames) h.add_slot_names(n);
  h.set_policy_dt_s(dt_s);
  h.set_distance_scale_m(200);
  h.mutable_checkpoint()->set_architecture(heads > 0 ? "ego-attention" : "MLP baseline");
  h.mutable_checkpoint()->set_attention_heads(heads);
  return h;
}

}  // namespace avdrl::evaluator::test

#endif  // AVDRL_TESTS_EVALUATOR_TEST_UTIL_H_
