#include "common/service/control_client.h"

#include "absl/strings/str_cat.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"

namespace avdrl::service {
namespace {

// Closing the socket must never wait for an unreachable learner.
constexpr std::chrono::milliseconds kLinger{0};

}  // namespace

ControlClient::ControlClient(std::string endpoint, SocketSetup setup)
    : ControlClient(nullptr, std::move(endpoint), std::move(setup)) {}

ControlClient::ControlClient(zmq::context_t* context, std::string endpoint, SocketSetup setup)
    : own_context_(context == nullptr ? std::make_unique<zmq::context_t>() : nullptr),
      context_(context == nullptr ? own_context_.get() : context),
      endpoint_(std::move(endpoint)),
      setup_(std::move(setup)) {
  if (absl::StatusOr<Endpoint> ep = ParseConnectEndpoint(endpoint_); ep.ok()) {
    endpoint_ = ep->ToString();
  } else {
    endpoint_error_ = ep.status();
    return;
  }
  Reconnect();
}

void ControlClient::Reconnect() {
  if (socket_) socket_->close();
  socket_ = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::dealer);
  SetLinger(*socket_, kLinger);
  // Do not queue requests on a connection that is not up: a dead learner is noticed at once.
  socket_->set(zmq::sockopt::immediate, 1);
  if (setup_) setup_(*socket_);
  try {
    socket_->connect(endpoint_);
  } catch (const zmq::error_t& e) {
    // Not expected after ParseConnectEndpoint; never let it end the process.
    endpoint_error_ = absl::InvalidArgumentError(
        absl::StrCat("cannot connect to '", endpoint_, "': ", e.what()));
  }
}

absl::StatusOr<proto::Envelope> ControlClient::Request(proto::Envelope request,
                                                       std::chrono::milliseconds timeout) {
  if (!endpoint_error_.ok()) return endpoint_error_;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const uint64_t id = next_request_id_++;
  request.set_protocol(kProtocolVersion);
  request.set_request_id(id);
  zmq::message_t msg = ToMessage(request);
  // Wait until the socket can send (the connection is up), then send without blocking.
  while (true) {
    zmq::pollitem_t item{static_cast<void*>(*socket_), 0, ZMQ_POLLOUT, 0};
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      Reconnect();
      return absl::UnavailableError(
          absl::StrCat("cannot reach the learner at ", endpoint_, " (no connection within ",
                       timeout.count(), " ms)"));
    }
    Poll(&item, 1, left);
    if (item.revents & ZMQ_POLLOUT) break;
  }
  if (!TrySend(*socket_, msg)) {
    Reconnect();
    return absl::UnavailableError(absl::StrCat("cannot send to the learner at ", endpoint_));
  }
  while (true) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    zmq::pollitem_t item{static_cast<void*>(*socket_), 0, ZMQ_POLLIN, 0};
    Poll(&item, 1, left);
    if (!(item.revents & ZMQ_POLLIN)) continue;
    zmq::message_t reply;
    if (!TryRecv(*socket_, &reply)) continue;
    absl::StatusOr<proto::Envelope> env = ParseEnvelope(reply.data(), reply.size());
    if (!env.ok()) return env.status();
    if (env->request_id() != id) continue;  // a late reply to an earlier request
    return env;
  }
  Reconnect();
  return absl::DeadlineExceededError(absl::StrCat("no reply from the learner at ", endpoint_,
                                                  " within ", timeout.count(), " ms"));
}

}  // namespace avdrl::service
