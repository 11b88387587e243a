// The learner's network thread against real ZeroMQ sockets on 127.0.0.1: registration, heartbeats,
// weights, status, chunk validation and rejection counting, expiry and back-pressure.
#include "learner/learner_server.h"

#include <algorithm>
#include <map>
#include <sstream>
#include <thread>

#include "common/service/control_client.h"
#include "common/service/endpoint.h"
#include "gtest/gtest.h"
#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;

class LearnerServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    state_ = std::make_unique<LearnerState>(8, 400ms);
    state_->weights.set_protocol(service::kProtocolVersion);
    state_->weights.set_version(3);
    state_->weights.set_phase(proto::PHASE_PPO);
    state_->weights.set_batch_id(7);
    state_->publish_seq = 1;
    state_->sync = true;
    state_->config.mutable_train()->set_num_envs(8);
    ServerOptions o;
    o.chunk_steps = 2;
    o.chunk_queue = 4;
    service::LearnerTransportOptions t;
    t.trajectory_bind = t.weights_bind = t.control_bind = "tcp://127.0.0.1:*";
    t.max_message_bytes = 1 << 20;
    server_ = std::make_unique<LearnerServer>(service::NewZmqLearnerTransport(t, &ctx_), state_.get(), o);
    ASSERT_TRUE(server_->Start().ok());
    client_ = std::make_unique<service::ControlClient>(
        &ctx_, "tcp://127.0.0.1:" + std::to_string(server_->control_port()));
  }
  void TearDown() override {
    client_.reset();
    server_->Stop();
  }

  proto::Envelope Call(proto::Envelope req) {
    auto r = client_->Request(std::move(req), 2000ms);
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? *r : proto::Envelope();
  }

  uint32_t Register(int envs) {
    proto::Envelope req;
    req.mutable_hello()->set_num_envs(envs);
    const proto::Envelope rep = Call(req);
    EXPECT_TRUE(rep.has_welcome()) << rep.DebugString();
    EXPECT_NE(rep.welcome().registration(), 0u);
    registrations_[rep.welcome().actor_id()] = rep.welcome().registration();
    return rep.welcome().actor_id();
  }

  // A heartbeat of `actor` with the registration token its Welcome gave (0 when it has none).
  proto::Envelope Heartbeat(uint32_t actor) {
    proto::Envelope hb;
    hb.mutable_heartbeat()->set_actor_id(actor);
    hb.mutable_heartbeat()->set_registration(registrations_[actor]);
    return hb;
  }
  std::map<uint32_t, uint64_t> registrations_;

  proto::TrajectoryChunk Chunk(uint32_t actor, int env_begin, int envs, uint64_t seq) {
    proto::TrajectoryChunk c;
    c.set_protocol(service::kProtocolVersion);
    c.set_actor_id(actor);
    c.set_registration(registrations_[actor]);
    c.set_sequence(seq);
    c.set_policy_version(3);
    c.set_phase(proto::PHASE_PPO);
    c.set_batch_id(7);
    c.set_env_begin(env_begin);
    c.set_num_envs(envs);
    c.set_num_steps(2);
    const int te = 2 * envs;
    for (int i = 0; i < te * 35; ++i) c.add_observations(0.1f);
    for (int i = 0; i < te * 2; ++i) c.add_actions(0.0f);
    for (int i = 0; i < te; ++i) {
      c.add_log_probs(-1.0f);
      c.add_values(0.5f);
      c.add_rewards(1.0f);
      c.add_truncation_values(0.0f);
    }
    c.set_terminated(std::string(te, '\0'));
    c.set_truncated(std::string(te, '\0'));
    for (int i = 0; i < envs; ++i) c.add_last_values(0.0f);
    return c;
  }

  void Push(const google::protobuf::Message& m) {
    zmq::message_t msg = service::ToMessage(m);
    PushRaw(std::move(msg));
  }
  void PushRaw(zmq::message_t msg) {
    if (!push_) {
      push_ = std::make_unique<zmq::socket_t>(ctx_, zmq::socket_type::push);
      service::SetLinger(*push_, 0ms);
      push_->connect("tcp://127.0.0.1:" + std::to_string(server_->trajectory_port()));
    }
    push_->send(msg, zmq::send_flags::none);
  }

  // Waits until the server has queued `chunks` chunk events or counted `rejects` rejections.
  bool WaitFor(std::function<bool()> pred) {
    for (int i = 0; i < 200; ++i) {
      {
        std::lock_guard<std::mutex> lock(state_->mu);
        if (pred()) return true;
      }
      std::this_thread::sleep_for(10ms);
    }
    return false;
  }
  int Chunks() {
    int n = 0;
    for (const auto& e : state_->events) n += e.kind == LearnerEvent::kChunk;
    return n;
  }
  int64_t Rejected(service::Reject r) { return state_->rejected[static_cast<int>(r)]; }

  zmq::context_t ctx_;
  std::unique_ptr<LearnerState> state_;
  std::unique_ptr<LearnerServer> server_;
  std::unique_ptr<service::ControlClient> client_;
  std::unique_ptr<zmq::socket_t> push_;
};

TEST_F(LearnerServerTest, WelcomesActorsWithARangeAndServesWeightsAndStatus) {
  proto::Envelope hello;
  hello.mutable_hello()->set_num_envs(4);
  hello.mutable_hello()->set_hostname("box");
  const proto::Envelope w = Call(hello);
  ASSERT_TRUE(w.has_welcome());
  EXPECT_EQ(w.welcome().env_begin(), 0);
  EXPECT_EQ(w.welcome().num_envs(), 4);
  EXPECT_EQ(w.welcome().current_version(), 3);
  EXPECT_EQ(w.welcome().trajectory_port(), static_cast<uint32_t>(server_->trajectory_port()));
  EXPECT_EQ(w.welcome().config().train().num_envs(), 8);
  proto::Envelope gw;
  gw.mutable_get_weights();
  EXPECT_EQ(Call(gw).weights().version(), 3);
  proto::Envelope gs;
  gs.mutable_get_status();
  const proto::Envelope st = Call(gs);
  EXPECT_EQ(st.status().actors_alive(), 1);
  ASSERT_EQ(st.status().actors_size(), 1);
  EXPECT_EQ(st.status().actors(0).hostname(), "box");
}

TEST_F(LearnerServerTest, RefusesAnActorWhenNoEnvsAreLeft) {
  Register(8);
  proto::Envelope hello;
  hello.mutable_hello()->set_num_envs(1);
  const proto::Envelope rep = Call(hello);
  ASSERT_TRUE(rep.has_error());
  EXPECT_EQ(rep.error().code(), proto::Error::NO_FREE_ENVS);
}

TEST_F(LearnerServerTest, HeartbeatsKeepActorsAliveAndSilentOnesExpire) {
  const uint32_t a = Register(4);
  const uint32_t b = Register(4);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(Call(Heartbeat(b)).heartbeat().current_version(), 3);
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(WaitFor([&] {
    for (const auto& e : state_->events) {
      if (e.kind == LearnerEvent::kActorDead && e.actor_id == a) return true;
    }
    return false;
  }));
  std::lock_guard<std::mutex> lock(state_->mu);
  EXPECT_EQ(state_->registry.Find(a), nullptr);
  EXPECT_NE(state_->registry.Find(b), nullptr);
}

TEST_F(LearnerServerTest, AnEarlierRegistrationOfAnIdIsToldToRegisterAgain) {
  // An actor whose id went to a newer registration (it was counted dead, or the learner restarted)
  // must not pass for the new holder: its heartbeats get UNKNOWN_ACTOR (so it registers again) and
  // its chunks are rejected, while the holder's own are served.
  const uint32_t a = Register(8);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  const uint64_t token = registrations_[a];
  registrations_[a] = token ^ 1;  // the earlier registration's token
  const proto::Envelope stale = Call(Heartbeat(a));
  ASSERT_TRUE(stale.has_error()) << stale.DebugString();
  EXPECT_EQ(stale.error().code(), proto::Error::UNKNOWN_ACTOR);
  EXPECT_NE(stale.error().message().find("no longer valid"), std::string::npos) << stale.error().message();
  Push(Chunk(a, 0, 8, 0));
  ASSERT_TRUE(WaitFor([&] {  // (WaitFor holds the state's lock)
    return state_->rejected[static_cast<int>(service::Reject::kUnknownActor)] >= 2;  // heartbeat + chunk
  }));
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    EXPECT_EQ(Chunks(), 0);
  }
  registrations_[a] = token;  // the holder's
  EXPECT_TRUE(Call(Heartbeat(a)).has_heartbeat());
  Push(Chunk(a, 0, 8, 0));
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
}

TEST_F(LearnerServerTest, UnknownActorHeartbeatGetsAnError) {
  proto::Envelope hb;
  hb.mutable_heartbeat()->set_actor_id(99);
  const proto::Envelope rep = Call(hb);
  ASSERT_TRUE(rep.has_error());
  EXPECT_EQ(rep.error().code(), proto::Error::UNKNOWN_ACTOR);
}

TEST_F(LearnerServerTest, AcceptsAValidChunkOfTheActiveBatch) {
  const uint32_t a = Register(4);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  Push(Chunk(a, 0, 4, 0));
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
}

TEST_F(LearnerServerTest, RejectsBadChunksCountingEachReason) {
  const uint32_t a = Register(4);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  using service::Reject;
  Push(proto::Hello());  // parses as a chunk with no fields: bad protocol
  PushRaw(zmq::message_t("\xff\xfe\xfd", 3));  // not a protobuf message: parse
  Push(Chunk(a, 0, 4, 0));  // good, seq 0
  {
    auto c = Chunk(a, 0, 4, 1);
    c.mutable_observations()->RemoveLast();
    Push(c);  // shape
  }
  {
    auto c = Chunk(a, 0, 4, 2);
    c.set_rewards(3, std::nanf(""));
    Push(c);  // non-finite
  }
  Push(Chunk(99, 0, 4, 3));  // unknown actor
  {
    auto c = Chunk(a, 0, 4, 4);
    c.set_policy_version(4);
    Push(c);  // future
  }
  {
    auto c = Chunk(a, 0, 4, 5);
    c.set_batch_id(6);
    Push(c);  // stale batch
  }
  Push(Chunk(a, 4, 4, 6));  // wrong range
  Push(Chunk(a, 0, 4, 0));  // duplicate sequence
  {
    auto c = Chunk(a, 0, 4, 7);
    c.set_protocol(99);
    Push(c);  // protocol
  }
  ASSERT_TRUE(WaitFor([&] {
    return Rejected(Reject::kParse) == 1 && Rejected(Reject::kProtocol) == 2 && Rejected(Reject::kShape) == 1 &&
           Rejected(Reject::kNonFinite) == 1 && Rejected(Reject::kUnknownActor) == 1 &&
           Rejected(Reject::kFutureVersion) == 1 && Rejected(Reject::kStale) == 1 &&
           Rejected(Reject::kWrongRange) == 1 && Rejected(Reject::kDuplicate) == 1;
  }));
  std::lock_guard<std::mutex> lock(state_->mu);
  EXPECT_EQ(Chunks(), 1);
}

// In the imitation phase the update reads the expert's labels of every step: a well-formed chunk
// without them is refused (it once reached the batch assembly and crashed the learner).
TEST_F(LearnerServerTest, ImitationChunksWithoutExpertLabelsAreRejected) {
  const uint32_t a = Register(4);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
    state_->weights.set_phase(proto::PHASE_IMITATION);
  }
  auto c = Chunk(a, 0, 4, 0);
  c.set_phase(proto::PHASE_IMITATION);
  Push(c);  // no labels
  ASSERT_TRUE(WaitFor([&] { return Rejected(service::Reject::kShape) == 1; }));
  auto labelled = Chunk(a, 0, 4, 1);
  labelled.set_phase(proto::PHASE_IMITATION);
  for (int i = 0; i < 2 * 4 * 2; ++i) labelled.add_expert_means(0.1f);
  for (int i = 0; i < 2 * 4; ++i) labelled.add_expert_values(1.0f);
  Push(labelled);
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
  std::lock_guard<std::mutex> lock(state_->mu);
  EXPECT_EQ(Rejected(service::Reject::kShape), 1);
}

// Finite but absurd numbers (one client's 3e38 rewards or values once made every parameter NaN)
// are refused like non-finite ones, naming the array and the bound.
TEST_F(LearnerServerTest, AbsurdValuesAreRejected) {
  const uint32_t a = Register(4);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  auto rewards = Chunk(a, 0, 4, 0);
  rewards.set_rewards(2, 3e38f);
  Push(rewards);
  auto values = Chunk(a, 0, 4, 1);
  values.set_values(0, -3e38f);
  Push(values);
  auto obs = Chunk(a, 0, 4, 2);
  obs.set_observations(5, 1e6f);
  Push(obs);
  auto logp = Chunk(a, 0, 4, 3);
  logp.set_log_probs(1, 1e30f);
  Push(logp);
  ASSERT_TRUE(WaitFor([&] { return Rejected(service::Reject::kNonFinite) == 4; }));
  Push(Chunk(a, 0, 4, 4));  // an ordinary chunk still goes through
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
}

// One chunk carrying a live actor's id and a huge sequence number once made every later chunk of
// that actor a duplicate, stalling a synchronous run for good. Sequences move forward by at most
// kMaxSequenceStep; a chunk's sequence is spent even when the chunk is rejected for another reason,
// so an actor's own stream never leaves the window.
TEST_F(LearnerServerTest, SequenceJumpsAreRejectedAndTheActorCarriesOn) {
  const uint32_t a = Register(4);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  Push(Chunk(a, 0, 4, 0));
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
  Push(Chunk(a, 0, 4, uint64_t{1} << 62));  // forged
  Push(Chunk(a, 0, 4, ~uint64_t{0}));       // forged, the largest uint64
  Push(Chunk(a, 0, 4, 1 + service::kMaxSequenceStep));  // one past the window
  ASSERT_TRUE(WaitFor([&] { return Rejected(service::Reject::kSequenceJump) == 3; }));
  {
    auto stale = Chunk(a, 0, 4, 1);
    stale.set_batch_id(6);
    Push(stale);  // rejected as stale, but sequence 1 is spent
  }
  ASSERT_TRUE(WaitFor([&] { return Rejected(service::Reject::kStale) == 1; }));
  Push(Chunk(a, 0, 4, 1));  // so a copy of it is a duplicate
  Push(Chunk(a, 0, 4, 2));  // and the actor's next chunk goes through
  Push(Chunk(a, 0, 4, 2 + service::kMaxSequenceStep));  // the last sequence inside the window
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 3; }));
  std::lock_guard<std::mutex> lock(state_->mu);
  EXPECT_EQ(Rejected(service::Reject::kDuplicate), 1);
  EXPECT_EQ(Rejected(service::Reject::kSequenceJump), 3);
  EXPECT_EQ(state_->events.back().chunk.sequence(), 2 + service::kMaxSequenceStep);
}

// 2,000 garbage frames once added 517 KB to learner.log. Rejections are counted exactly and logged
// at most a few per kind per window, the next line saying how many were left out.
TEST_F(LearnerServerTest, RejectionsAreCountedExactlyButLoggedAtABoundedRate) {
  std::ostringstream captured;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(captured);
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  constexpr int kFrames = 2000;
  for (int i = 0; i < kFrames; ++i) PushRaw(zmq::message_t(std::string("garbage")));
  zmq::socket_t dealer(ctx_, zmq::socket_type::dealer);
  service::SetLinger(dealer, 0ms);
  dealer.connect("tcp://127.0.0.1:" + std::to_string(server_->control_port()));
  for (int i = 0; i < 300; ++i) dealer.send(zmq::message_t(std::string("not an envelope")), zmq::send_flags::none);
  const bool all = WaitFor([&] { return Rejected(service::Reject::kParse) == kFrames + 300; });
  spdlog::set_default_logger(previous);
  ASSERT_TRUE(all) << "parse rejections counted: " << Rejected(service::Reject::kParse);
  const std::string log = captured.str();
  const int lines = static_cast<int>(std::count(log.begin(), log.end(), '\n'));
  EXPECT_LE(lines, 10) << log.substr(0, 2000);  // 5 per kind (trajectory parse, control parse)
  EXPECT_GE(lines, 2) << log;
  EXPECT_LT(log.size(), 4000u);
}

TEST_F(LearnerServerTest, OversizedMessagesAreRefusedByTheSocket) {
  const uint32_t a = Register(8);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  auto big = Chunk(a, 0, 8, 0);
  for (int i = 0; i < 300000; ++i) big.add_observations(0.0f);  // > 1 MiB
  Push(big);
  Push(Chunk(a, 0, 8, 1));  // the connection was dropped; PUSH reconnects and delivers this one
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 1; }));
  std::lock_guard<std::mutex> lock(state_->mu);
  EXPECT_EQ(state_->events.back().chunk.sequence(), 1u);
  // The socket refused it (ZMQ_MAXMSGSIZE): it never reached the chunk checks, which would have
  // rejected it for its shape.
  for (int r = 0; r < service::kNumRejects; ++r) {
    EXPECT_EQ(state_->rejected[r], 0) << service::RejectName(static_cast<service::Reject>(r));
  }
}

TEST_F(LearnerServerTest, StopsReadingChunksWhileTheQueueIsFull) {
  const uint32_t a = Register(8);
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->active.insert(a);
  }
  for (uint64_t s = 0; s < 10; ++s) Push(Chunk(a, 0, 8, s));
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 4; }));  // chunk_queue
  std::this_thread::sleep_for(200ms);
  // The control socket stays served while the trajectories wait.
  EXPECT_TRUE(Call(Heartbeat(a)).has_heartbeat());
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    EXPECT_EQ(Chunks(), 4);
    EXPECT_EQ(state_->QueuedChunks(), 4);
    state_->events.clear();
  }
  ASSERT_TRUE(WaitFor([&] { return Chunks() == 4; }));  // the next ones flow once there is room
}

TEST_F(LearnerServerTest, PublishesEachNewVersion) {
  zmq::socket_t sub(ctx_, zmq::socket_type::sub);
  service::SetLinger(sub, 0ms);
  sub.set(zmq::sockopt::subscribe, "");
  sub.set(zmq::sockopt::conflate, 1);
  sub.connect("tcp://127.0.0.1:" + std::to_string(server_->weights_port()));
  std::this_thread::sleep_for(200ms);  // PUB drops messages for subscribers still joining
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->weights.set_version(4);
    ++state_->publish_seq;
  }
  proto::PolicyWeights w;
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (w.version() != 4 && std::chrono::steady_clock::now() < deadline) {
    zmq::pollitem_t item{static_cast<void*>(sub), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, 100ms);
    if (!(item.revents & ZMQ_POLLIN)) continue;
    zmq::message_t msg;
    ASSERT_TRUE(sub.recv(msg));
    ASSERT_TRUE(w.ParseFromArray(msg.data(), static_cast<int>(msg.size())));
  }
  EXPECT_EQ(w.version(), 4);
}

}  // namespace
}  // namespace avdrl::learner
