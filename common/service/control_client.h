// ControlClient: request/reply over the learner's control socket (DEALER -> ROUTER) with a deadline
// on every request. Used by actors, the evaluator and `avdrl-learner status`.
//
// Lazy Pirate: a request that times out closes and reopens the socket, so a reply that arrives late
// can never be taken for the answer to a later request, and nothing queued for a dead learner is
// replayed when it returns. Replies are matched by request id; others are discarded.
// Not thread-safe: one thread per client.
#ifndef AVDRL_COMMON_SERVICE_CONTROL_CLIENT_H_
#define AVDRL_COMMON_SERVICE_CONTROL_CLIENT_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/service/endpoint.h"
#include "proto/wire.pb.h"
#include "zmq.hpp"

namespace avdrl::service {

class ControlClient {
 public:
  // Sets options (e.g. CURVE keys) on every new socket before it connects.
  using SocketSetup = service::SocketSetup;

  // A client with a ZeroMQ context of its own (one-off clients: the evaluator, `status`).
  explicit ControlClient(std::string endpoint, SocketSetup setup = nullptr);
  // `context` must outlive the client. `endpoint` is the learner's control socket, as
  // ParseConnectEndpoint reads it (tcp://HOST:PORT, or HOST:PORT). An endpoint it refuses (or that
  // zmq refuses) does not throw: every Request then fails with InvalidArgument naming it.
  ControlClient(zmq::context_t* context, std::string endpoint, SocketSetup setup = nullptr);

  // Sends `request` (protocol and request id are filled in) and waits for its reply until
  // `timeout`. DeadlineExceeded on timeout (naming the endpoint), Unavailable if the message could
  // not be sent, InvalidArgument/FailedPrecondition if the reply does not parse / has another
  // protocol version. An Error reply is returned as an Envelope, not as a failed status.
  absl::StatusOr<proto::Envelope> Request(proto::Envelope request,
                                          std::chrono::milliseconds timeout);

  // tcp://HOST:PORT (the normalised form), or the text given when it is not a valid endpoint.
  const std::string& endpoint() const { return endpoint_; }

 private:
  void Reconnect();

  std::unique_ptr<zmq::context_t> own_context_;  // the one-off clients' context
  zmq::context_t* context_;
  std::string endpoint_;
  SocketSetup setup_;
  std::unique_ptr<zmq::socket_t> socket_;
  absl::Status endpoint_error_;  // why endpoint_ cannot be connected to (then socket_ is unused)
  uint64_t next_request_id_ = 1;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_CONTROL_CLIENT_H_
