// LearnerServer: the learner's network thread. Owns the transport (service::LearnerTransport: the
// trajectory, weights and control channels; ZeroMQ in the binary, a fake in tests), answers control requests (hello, heartbeat, weights, checkpoint,
// status), validates incoming chunks and queues accepted ones for the training thread, publishes
// each new version, and expires actors that stop sending heartbeats.
//
// Back-pressure: while the event queue is full the server stops reading the trajectory channel, its
// receive queue fills up (to its high-water mark), and the actors' sends block.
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
#include "common/service/transport.h"
#include "common/sim/shapes.h"

namespace avdrl::learner {

struct ServerOptions {
  int chunk_queue = 16;
  std::chrono::milliseconds expiry_check{100};
  int obs_size = sim::kObsSize;
  int action_dim = sim::kActionDim;
  int chunk_steps = 64;
  // Reads a checkpoint for GetCheckpoint (version < 0: the latest). Runs on the network thread.
  std::function<absl::StatusOr<proto::CheckpointReply>(int64_t version)> load_checkpoint;

  static ServerOptions FromConfig(const proto::LearnerConfig& c);
};

// The answer to GetStatus: state.status plus the actors alive (with their heartbeat ages at `now`),
// the env slots and the rejected-message counts. REQUIRES: state.mu held.
void FillStatus(const LearnerState& state, Clock::time_point now, proto::Status* out);

class LearnerServer {
 public:
  // `state` must outlive the server.
  LearnerServer(std::unique_ptr<service::LearnerTransport> transport, LearnerState* state,
                ServerOptions options);
  ~LearnerServer();

  // Binds the transport (errors name the address) and starts the thread.
  absl::Status Start();
  // Stops the thread and closes the transport (bounded linger).
  void Stop();

  // The ports actually bound (useful with tcp://127.0.0.1:*).
  int trajectory_port() const { return trajectory_port_; }
  int weights_port() const { return weights_port_; }
  int control_port() const { return control_port_; }

 private:
  void Run();
  void HandleControl(const service::ControlRequest& request);
  void HandleChunk(const std::string& body);
  void Reply(const std::string& peer, const proto::Envelope& reply);
  void PublishIfNew();

  std::unique_ptr<service::LearnerTransport> transport_;
  LearnerState* state_;
  ServerOptions options_;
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
