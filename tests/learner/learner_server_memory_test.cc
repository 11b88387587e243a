// Per-client bounds of the learner's network thread, against real ZeroMQ sockets on 127.0.0.1:
// clients that send requests and never read the replies, and weight subscribers that never read,
// must cost the learner a bounded amount of memory (they once grew it by hundreds of MB).
#include <atomic>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "gtest/gtest.h"
#include "learner/learner_server.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;

// AddressSanitizer keeps freed memory in quarantine (up to 256 MiB), which hides what this test
// measures; the Release pass runs it.
#if defined(__SANITIZE_ADDRESS__)
#define AVDRL_SKIP_UNDER_ASAN() GTEST_SKIP() << "RSS is not meaningful under AddressSanitizer"
#else
#define AVDRL_SKIP_UNDER_ASAN() (void)0
#endif

// Resident set size of this process, in MiB (from /proc/self/status).
double RssMiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  ADD_FAILURE() << "no VmRSS in /proc/self/status";
  return 0;
}

constexpr int kReplyFloats = 256 << 10;  // 1 MiB of parameters per reply

class LearnerServerMemoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    state_ = std::make_unique<LearnerState>(8, 10s);
    state_->weights.set_protocol(service::kProtocolVersion);
    state_->weights.set_version(1);
    state_->weights.set_phase(proto::PHASE_PPO);
    state_->publish_seq = 1;
    ServerOptions o;
    service::LearnerTransportOptions t;
    t.trajectory_bind = t.weights_bind = t.control_bind = "tcp://127.0.0.1:*";
    t.max_message_bytes = 8 << 20;
    o.load_checkpoint = [this](int64_t) -> absl::StatusOr<proto::CheckpointReply> {
      proto::CheckpointReply r;
      r.set_path("ckpt.pb");
      r.mutable_checkpoint()->mutable_parameters()->Resize(kReplyFloats, 0.5f);
      ++served_;
      return r;
    };
    server_ = std::make_unique<LearnerServer>(service::NewZmqLearnerTransport(t, &ctx_), state_.get(), o);
    ASSERT_TRUE(server_->Start().ok());
  }
  void TearDown() override { server_->Stop(); }

  // A socket that reads nothing and buffers as little as ZeroMQ and the kernel allow, so that
  // anything queued is queued on the learner's side.
  std::unique_ptr<zmq::socket_t> Deaf(zmq::socket_type type, int port) {
    auto s = std::make_unique<zmq::socket_t>(ctx_, type);
    service::SetLinger(*s, 0ms);
    s->set(zmq::sockopt::rcvhwm, 1);
    s->set(zmq::sockopt::rcvbuf, 4096);
    if (type == zmq::socket_type::sub) s->set(zmq::sockopt::subscribe, "");
    s->connect("tcp://127.0.0.1:" + std::to_string(port));
    return s;
  }

  zmq::context_t ctx_;
  std::unique_ptr<LearnerState> state_;
  std::unique_ptr<LearnerServer> server_;
  std::atomic<int> served_{0};
};

TEST_F(LearnerServerMemoryTest, ClientsThatNeverReadRepliesCostABoundedAmount) {
  AVDRL_SKIP_UNDER_ASAN();
  constexpr int kClients = 3, kRequests = 300;
  std::vector<std::unique_ptr<zmq::socket_t>> clients;
  for (int c = 0; c < kClients; ++c) clients.push_back(Deaf(zmq::socket_type::dealer, server_->control_port()));
  const double before = RssMiB();
  for (int i = 0; i < kRequests; ++i) {
    for (auto& c : clients) {
      proto::Envelope req;
      req.set_protocol(service::kProtocolVersion);
      req.set_request_id(static_cast<uint64_t>(i + 1));
      req.mutable_get_checkpoint();
      zmq::message_t msg = service::ToMessage(req);
      ASSERT_TRUE(c->send(msg, zmq::send_flags::none));
    }
  }
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (served_.load() < kClients * kRequests && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_EQ(served_.load(), kClients * kRequests) << "the learner did not answer every request";
  std::this_thread::sleep_for(200ms);  // let the I/O thread queue what it will
  const double grown = RssMiB() - before;
  // Unbounded, the replies (1 MiB each) would be 900 MiB; bounded, at most send_hwm of them per
  // client wait in the learner, plus what the kernel buffers.
  EXPECT_LT(grown, 150.0) << "the learner grew by " << grown << " MiB";
}

TEST_F(LearnerServerMemoryTest, SubscribersThatNeverReadCostABoundedAmount) {
  AVDRL_SKIP_UNDER_ASAN();
  state_->weights.mutable_policy()->mutable_parameters()->Resize(kReplyFloats, 0.25f);
  constexpr int kSubscribers = 5, kVersions = 300;
  std::vector<std::unique_ptr<zmq::socket_t>> subs;
  for (int s = 0; s < kSubscribers; ++s) subs.push_back(Deaf(zmq::socket_type::sub, server_->weights_port()));
  std::this_thread::sleep_for(300ms);  // PUB drops messages for subscribers still joining
  const double before = RssMiB();
  for (int v = 0; v < kVersions; ++v) {
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      state_->weights.set_version(2 + v);
      ++state_->publish_seq;
    }
    std::this_thread::sleep_for(10ms);  // the network thread publishes once per loop
  }
  std::this_thread::sleep_for(300ms);
  const double grown = RssMiB() - before;
  // Unbounded, every version waits for every subscriber (ZeroMQ shares one copy of a message
  // among its subscribers' queues: 300 MiB); bounded, send_hwm versions do.
  EXPECT_LT(grown, 100.0) << "the learner grew by " << grown << " MiB";
}

}  // namespace
}  // namespace avdrl::learner
