// An actor checks the learner's Welcome before acting on it: a Welcome whose env range lies
// outside the run's slots, or is larger than the actor asked for, is a clear error (a Welcome with
// 20,000,000 envs once made an actor allocate 330 MB/s). A fake learner on 127.0.0.1 answers.
#include <atomic>
#include <chrono>
#include <string>
#include <thread>

#include "actor/actor.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "common/util/proto_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl::actor {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;

// Answers every Hello on a ROUTER with `welcome` (config filled in) until stopped.
class FakeLearner {
 public:
  explicit FakeLearner(proto::Welcome welcome) : welcome_(std::move(welcome)) {
    router_.set(zmq::sockopt::linger, 0);
    router_.bind("tcp://127.0.0.1:*");
    endpoint_ = router_.get(zmq::sockopt::last_endpoint);
    thread_ = std::thread([this] { Serve(); });
  }
  ~FakeLearner() {
    stop_ = true;
    thread_.join();
  }
  const std::string& endpoint() const { return endpoint_; }

 private:
  void Serve() {
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (!stop_ && std::chrono::steady_clock::now() < deadline) {
      zmq::pollitem_t item{static_cast<void*>(router_), 0, ZMQ_POLLIN, 0};
      zmq::poll(&item, 1, 20ms);
      if (!(item.revents & ZMQ_POLLIN)) continue;
      zmq::message_t id, body;
      if (!router_.recv(id) || !id.more() || !router_.recv(body)) continue;
      absl::StatusOr<proto::Envelope> req = service::ParseEnvelope(body.data(), body.size());
      if (!req.ok() || !req->has_hello()) continue;
      proto::Envelope rep;
      rep.set_protocol(service::kProtocolVersion);
      rep.set_request_id(req->request_id());
      *rep.mutable_welcome() = welcome_;
      zmq::message_t out = service::ToMessage(rep);
      router_.send(id, zmq::send_flags::sndmore);
      router_.send(out, zmq::send_flags::none);
    }
  }

  proto::Welcome welcome_;
  zmq::context_t ctx_;
  zmq::socket_t router_{ctx_, zmq::socket_type::router};
  std::string endpoint_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

proto::Welcome AWelcome(int env_begin, int num_envs) {
  proto::Welcome w;
  const absl::Status s = ParseTextProto(R"pb(
    sim { lanes_count: 3 vehicles_count: 20 policy_frequency_hz: 5 duration_s: 10 }
    model { architecture: ARCH_MLP mlp_hidden_size: 32 feature_size: 16 head_hidden_size: 16 }
    ppo { minibatch_size: 32 num_epochs: 2 }
    train { seed: 3 num_envs: 8 steps_per_env: 32 total_env_steps: 256 }
    learner { chunk_steps: 32 }
  )pb", "<test>", w.mutable_config());
  EXPECT_TRUE(s.ok()) << s;
  w.set_actor_id(1);
  w.set_env_begin(env_begin);
  w.set_num_envs(num_envs);
  w.set_trajectory_port(1);
  w.set_weights_port(2);
  return w;
}

absl::Status RunActorAgainst(const proto::Welcome& welcome, int envs_asked) {
  FakeLearner learner(welcome);
  ActorOptions o;
  o.learner = learner.endpoint();
  o.num_envs = envs_asked;
  o.give_up_after = 5s;
  absl::StatusOr<std::unique_ptr<service::ActorTransport>> transport =
      service::NewZmqActorTransport(o.learner);
  if (!transport.ok()) return transport.status();
  Actor actor(*std::move(transport), o);
  std::atomic<bool> stop{false};
  return actor.Run(&stop);
}

TEST(ActorWelcomeTest, AnEnvRangeBeyondTheRunsSlotsIsRefused) {
  const auto t0 = std::chrono::steady_clock::now();
  const absl::Status s = RunActorAgainst(AWelcome(0, 20000000), 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("assigns envs [0, 20000000)"));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
  EXPECT_EQ(RunActorAgainst(AWelcome(6, 4), 0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunActorAgainst(AWelcome(-1, 2), 0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RunActorAgainst(AWelcome(0, 0), 0).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ActorWelcomeTest, MoreEnvsThanAskedForAreRefused) {
  const absl::Status s = RunActorAgainst(AWelcome(0, 8), 4);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("asked for 4 of the run's 8"));
}

TEST(ActorWelcomeTest, AnInvalidConfigIsRefused) {
  proto::Welcome w = AWelcome(0, 4);
  w.mutable_config()->mutable_ppo()->set_gamma(7);
  const absl::Status s = RunActorAgainst(w, 4);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("the learner's Welcome"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("gamma"));
}

}  // namespace
}  // namespace avdrl::actor
