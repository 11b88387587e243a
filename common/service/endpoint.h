// ZeroMQ TCP endpoints ("tcp://HOST:PORT") and the socket options every avdrl socket shares.
#ifndef AVDRL_COMMON_SERVICE_ENDPOINT_H_
#define AVDRL_COMMON_SERVICE_ENDPOINT_H_

#include <chrono>
#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "zmq.hpp"

namespace avdrl::service {

// Sets options (CURVE keys, a ZAP domain) on a ZeroMQ socket before it binds or connects
// (service::CurveClientSetup, CurveServer::AsSocketSetup).
using SocketSetup = std::function<void(zmq::socket_t&)>;

struct Endpoint {
  std::string host;  // a name, an IPv4 address, or "*" (bind only)
  int port = 0;      // 1..65535, or 0 for "any free port" (bind only, written "*")

  std::string ToString() const;  // tcp://host:port
  // Loopback hosts: localhost, 127.x.y.z, ::1.
  bool IsLoopback() const;
};

// Parses "tcp://HOST:PORT" (PORT may be "*" when `allow_wildcard_port`). HOST is a name or an IPv4
// address (letters, digits, '.', '-', '_'), "*", or a bracketed IPv6 address ("[::1]"), so that
// nothing accepted here makes zmq's connect or bind throw on its syntax. InvalidArgument otherwise,
// naming the text and what is wrong.
absl::StatusOr<Endpoint> ParseEndpoint(const std::string& text, bool allow_wildcard_port = false);

// For the addresses people type to reach a learner (avdrl-learner status --connect, avdrl-actor
// --learner, avdrl-evaluator run --follow / --checkpoint): "tcp://HOST:PORT", or "HOST:PORT" without
// a scheme, taken as tcp://HOST:PORT. Refuses, with InvalidArgument naming the text, any other
// scheme (ipc://, http://, ...), a missing port, and "*" as host or port (connect needs both).
absl::StatusOr<Endpoint> ParseConnectEndpoint(const std::string& text);

// "HOST:PORT" without a scheme (as ParseConnectEndpoint accepts it) as "tcp://HOST:PORT"; with
// `allow_at_suffix`, also "HOST:PORT@SUFFIX" as "tcp://HOST:PORT@SUFFIX" (the suffix unchecked, e.g.
// @latest). Any other text, a scheme's included, comes back unchanged for the caller's own checks.
std::string WithTcpScheme(const std::string& text, bool allow_at_suffix = false);

// Whether `text` starts with a URL scheme: letters, digits, '+', '-' or '.' (the first a letter)
// followed by "://".
bool HasScheme(const std::string& text);

// The same host with another port: how an actor reaches the learner's other sockets.
inline Endpoint WithPort(const Endpoint& e, int port) { return Endpoint{e.host, port}; }

// The port a socket actually bound (after binding "tcp://host:*"), from ZMQ_LAST_ENDPOINT.
int BoundPort(const zmq::socket_t& socket);

// zmq::poll that treats an interrupted call (EINTR: a signal such as Ctrl-C arrived) as a timeout
// with no events, instead of throwing. Returns the number of ready items.
int Poll(zmq::pollitem_t* items, size_t count, std::chrono::milliseconds timeout);

// Non-blocking receive / send; false when nothing could be moved now (EAGAIN) or a signal
// interrupted the call.
bool TryRecv(zmq::socket_t& socket, zmq::message_t* msg);
bool TrySend(zmq::socket_t& socket, zmq::message_t& msg, bool more = false);

// Bounded linger so that closing a socket never hangs on an unreachable peer.
void SetLinger(zmq::socket_t& socket, std::chrono::milliseconds linger);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_ENDPOINT_H_
