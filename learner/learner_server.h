// LearnerServer: the learner's network thread. Owns the three sockets (PULL trajectories, PUB
// weights, ROUTER control), answers control requests (hello, heartbeat, weights, checkpoint,
// status), validates incoming chunks and queues accepted ones for the training thread, publishes
// each new version, and expires actors that stop sending heartbeats.
//
// Back-pressure: while the event queue is full the server stops reading the PULL socket, its
// receive queue fills up to its high-water mark, and the actors' PUSH sockets block.
#ifndef AVDRL_LEARNER_LEARNER_SERVER_H_
#define AVDRL_LEARNER_LEARNER_SERVER_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "learner/learner_state.h"
#include "proto/service.pb.h"
#include "common/service/log_limiter.h"
#include "common/sim/shapes.h"
#include "zmq.hpp"

namespace avdrl::learner {

struct ServerOptions {
  std::string trajectory_bind;
  std::string weights_bind;
  std::string control_bind;
  // An extra control endpoint bound before socket_setup runs, so without CURVE (loopback only).
  std::string control_local_bind;
  int64_t max_message_bytes = 64 << 20;
  int receive_hwm = 4;
  int receive_buffer_bytes = 256 << 10;
  // Outgoing messages queued per peer on the control (ROUTER) and weights (PUB) sockets. A client
  // that sends requests but never reads the replies, or a subscriber that never reads, costs at
  // most this many messages; later ones to it are dropped (a control client retries, and an actor
  // fetches weights it missed when its heartbeat shows a newer version).
  int send_hwm = 8;
  int chunk_queue = 16;
  std::chrono::milliseconds linger{1000};
  std::chrono::milliseconds expiry_check{100};
  int obs_size = sim::kObsSize;
  int action_dim = sim::kActionDim;
  int chunk_steps = 64;
  // Sets security options (CURVE server keys, ZAP domain) on each socket before it binds.
  std::function<void(zmq::socket_t&)> socket_setup;
  // Reads a checkpoint for GetCheckpoint (version < 0: the latest). Runs on the network thread.
  std::function<absl::StatusOr<proto::CheckpointReply>(int64_t version)> load_checkpoint;

  static ServerOptions FromConfig(const proto::LearnerConfig& c);
};

// The answer to GetStatus: state.status plus the actors alive (with their heartbeat ages at `now`),
// the env slots and the rejected-message counts. REQUIRES: state.mu held.
void FillStatus(const LearnerState& state, Clock::time_point now, proto::Status* out);

class LearnerServer {
 public:
  // `state` and `context` must outlive the server.
  LearnerServer(zmq::context_t* context, LearnerState* state, ServerOptions options);
  ~LearnerServer();

  // Binds the sockets (errors name the address) and starts the thread.
  absl::Status Start();
  // Stops the thread and closes the sockets (bounded linger).
  void Stop();

  // The ports actually bound (useful with tcp://127.0.0.1:*).
  int trajectory_port() const { return trajectory_port_; }
  int weights_port() const { return weights_port_; }
  int control_port() const { return control_port_; }

 private:
  void Run();
  void HandleControl(zmq::message_t& routing_id, zmq::message_t& body);
  void HandleChunk(zmq::message_t& body);
  void Reply(const zmq::message_t& routing_id, const proto::Envelope& reply);
  void PublishIfNew();

  zmq::context_t* context_;
  LearnerState* state_;
  ServerOptions options_;
  std::unique_ptr<zmq::socket_t> pull_, pub_, router_;
  // Rejections are logged at most 5 per kind (channel and reason) per 10 s: a flood of bad frames
  // costs the log a few lines, the counts stay exact. Network thread only.
  service::LogLimiter log_limiter_{5, std::chrono::seconds(10)};
  void LogRejection(const std::string& line, const std::string& kind);
  int trajectory_port_ = 0, weights_port_ = 0, control_port_ = 0;
  uint64_t published_seq_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_LEARNER_SERVER_H_
