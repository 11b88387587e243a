// The transport between actors and the learner, behind two interfaces, so that the processes'
// logic (actor/actor.cc, learner/learner_server.cc) never names a socket:
//
//   ActorTransport    an actor's three channels: control requests with a deadline (DEALER ->
//                     ROUTER), chunks out (PUSH -> PULL, back-pressured), weights broadcasts in
//                     (SUB <- PUB, conflated: only the newest matters).
//   LearnerTransport  the learner's side of the same three channels.
//
// The ZeroMQ implementations (NewZmqActorTransport, NewZmqLearnerTransport; common/service/
// transport.cc) are what the binaries use; common/service/fake_transport.h is an in-memory one
// with fault injection for tests. Messages are serialised protobufs as bytes; the transport knows
// nothing of their contents except the control channel's envelope (request ids, protocol).
#ifndef AVDRL_COMMON_SERVICE_TRANSPORT_H_
#define AVDRL_COMMON_SERVICE_TRANSPORT_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/service/endpoint.h"
#include "proto/run.pb.h"
#include "proto/wire.pb.h"

namespace avdrl::service {

class ActorTransport {
 public:
  virtual ~ActorTransport() = default;

  // One request and its reply on the control channel (protocol and request id are filled in),
  // within `timeout`: ControlClient's semantics (DeadlineExceeded / Unavailable when the learner
  // does not answer; an Error reply is an Envelope, not a failed status).
  virtual absl::StatusOr<proto::Envelope> Request(proto::Envelope request,
                                                  std::chrono::milliseconds timeout) = 0;

  // Opens the trajectory and weights channels toward these ports of the learner (the control
  // channel's host), with the run's actor settings (send queue, buffer); a channel already open
  // to the same port stays as it is.
  virtual absl::Status OpenData(int trajectory_port, int weights_port,
                                const proto::ActorConfig& config) = 0;

  // Sends one chunk if the channel takes it within `wait`; false when it did not (back-pressure,
  // or no learner), and the caller tries again.
  virtual bool SendChunk(const std::string& bytes, std::chrono::milliseconds wait) = 0;

  // The next weights broadcast, waiting at most `wait` for one; nullopt when none came.
  virtual std::optional<std::string> NextBroadcast(std::chrono::milliseconds wait) = 0;
};

// A control request as the learner receives it: the peer to answer and the request's bytes.
struct ControlRequest {
  std::string peer;
  std::string body;
};

class LearnerTransport {
 public:
  virtual ~LearnerTransport() = default;

  // Binds the three channels. Errors (Unavailable) name the address.
  virtual absl::Status Bind() = 0;
  // The ports bound (a "tcp://127.0.0.1:*" bind picks one). After Bind.
  virtual int trajectory_port() const = 0;
  virtual int weights_port() const = 0;
  virtual int control_port() const = 0;

  // Waits at most `wait` until a control request, or with `chunks` a chunk, can be read.
  virtual void Wait(std::chrono::milliseconds wait, bool chunks) = 0;
  // The next control request / chunk if one has arrived; never blocks.
  virtual std::optional<ControlRequest> NextRequest() = 0;
  virtual std::optional<std::string> NextChunk() = 0;
  // Never block: a reply to a peer that is gone or does not read is dropped (it retries), and so
  // is a broadcast a subscriber does not read (it fetches the weights it missed).
  virtual void Reply(const std::string& peer, const std::string& bytes) = 0;
  virtual void Publish(const std::string& bytes) = 0;
  // Closes the channels (bounded linger). Idempotent.
  virtual void Close() = 0;
};

// The ZeroMQ actor transport toward the learner's control socket `endpoint` (tcp://HOST:PORT or
// HOST:PORT). InvalidArgument naming the endpoint when it is not one. `setup` runs on every
// socket before it connects. The transport owns its ZeroMQ context.
absl::StatusOr<std::unique_ptr<ActorTransport>> NewZmqActorTransport(const std::string& endpoint,
                                                                     SocketSetup setup = nullptr);

struct LearnerTransportOptions {
  std::string trajectory_bind;
  std::string weights_bind;
  std::string control_bind;
  // An extra control endpoint bound before `setup` runs, so without CURVE (loopback only).
  std::string control_local_bind;
  int64_t max_message_bytes = 64 << 20;
  int receive_hwm = 4;
  int receive_buffer_bytes = 256 << 10;
  // Outgoing messages queued per peer on the control and weights channels: a client that sends
  // requests but never reads the replies, or a subscriber that never reads, costs at most this
  // many messages; later ones to it are dropped.
  int send_hwm = 8;
  std::chrono::milliseconds linger{1000};
  SocketSetup setup;  // on each socket before it binds

  static LearnerTransportOptions FromConfig(const proto::LearnerConfig& c);
};

// The ZeroMQ learner transport, in `context` (the one a CurveServer's ZAP handler runs in; it must
// outlive the transport), or in a context of its own when null.
std::unique_ptr<LearnerTransport> NewZmqLearnerTransport(LearnerTransportOptions options,
                                                         zmq::context_t* context = nullptr);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_TRANSPORT_H_
