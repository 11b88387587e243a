#include "common/service/endpoint.h"

#include <cerrno>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace avdrl::service {

std::string Endpoint::ToString() const {
  return absl::StrCat("tcp://", host, ":", port == 0 ? std::string("*") : std::to_string(port));
}

bool Endpoint::IsLoopback() const {
  return host == "localhost" || absl::StartsWith(host, "127.") || host == "::1" || host == "[::1]";
}

absl::StatusOr<Endpoint> ParseEndpoint(const std::string& text, bool allow_wildcard_port) {
  auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", text, "' is not a valid endpoint (expected tcp://HOST:PORT): ", why));
  };
  const absl::string_view prefix = "tcp://";
  if (!absl::StartsWith(text, prefix)) return bad("it must start with tcp://");
  const std::string rest = text.substr(prefix.size());
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) return bad("missing host or port");
  Endpoint e;
  e.host = rest.substr(0, colon);
  const std::string port = rest.substr(colon + 1);
  if (port == "*") {
    if (!allow_wildcard_port) return bad("a port number is needed here");
    e.port = 0;
    return e;
  }
  int value = 0;
  if (!absl::SimpleAtoi(port, &value) || value < 1 || value > 65535) {
    return bad(absl::StrCat("port '", port, "' is not in 1..65535"));
  }
  e.port = value;
  return e;
}

int BoundPort(const zmq::socket_t& socket) {
  const std::string last = socket.get(zmq::sockopt::last_endpoint);
  const size_t colon = last.rfind(':');
  int port = 0;
  if (colon != std::string::npos) (void)absl::SimpleAtoi(last.substr(colon + 1), &port);
  return port;
}

int Poll(zmq::pollitem_t* items, size_t count, std::chrono::milliseconds timeout) {
  try {
    return zmq::poll(items, count, timeout);
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    for (size_t i = 0; i < count; ++i) items[i].revents = 0;
    return 0;
  }
}

bool TryRecv(zmq::socket_t& socket, zmq::message_t* msg) {
  try {
    return socket.recv(*msg, zmq::recv_flags::dontwait).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

bool TrySend(zmq::socket_t& socket, zmq::message_t& msg, bool more) {
  try {
    const zmq::send_flags flags =
        more ? zmq::send_flags::dontwait | zmq::send_flags::sndmore : zmq::send_flags::dontwait;
    return socket.send(msg, flags).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() != EINTR) throw;
    return false;
  }
}

void SetLinger(zmq::socket_t& socket, std::chrono::milliseconds linger) {
  socket.set(zmq::sockopt::linger, static_cast<int>(linger.count()));
}

}  // namespace avdrl::service
