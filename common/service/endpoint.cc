#include "common/service/endpoint.h"

#include <cerrno>

#include "absl/strings/ascii.h"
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

namespace {

// A host zmq's tcp transport parses: a name or IPv4 address, "*", or "[IPv6]".
bool ValidHost(const std::string& host) {
  if (host.empty()) return false;
  if (host == "*") return true;
  if (host.front() == '[') {
    if (host.size() < 3 || host.back() != ']') return false;
    for (size_t i = 1; i + 1 < host.size(); ++i) {
      const char c = host[i];
      if (!absl::ascii_isxdigit(static_cast<unsigned char>(c)) && c != ':' && c != '.') return false;
    }
    return true;
  }
  if (!absl::ascii_isalnum(static_cast<unsigned char>(host.front()))) return false;
  for (char c : host) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '_') {
      return false;
    }
  }
  return true;
}

// HOST:PORT after the scheme; `text` and `expected` only for the messages.
absl::StatusOr<Endpoint> ParseHostPort(const std::string& text, const std::string& rest,
                                       bool allow_wildcard_port, absl::string_view expected) {
  auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", text, "' is not a valid endpoint (expected ", expected, "): ", why));
  };
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) return bad("missing host or port");
  Endpoint e;
  e.host = rest.substr(0, colon);
  if (!ValidHost(e.host)) {
    return bad(absl::StrCat("host '", e.host,
                            "' is not a name, an IPv4 address or a bracketed IPv6 address"));
  }
  const std::string port = rest.substr(colon + 1);
  if (port == "*") {
    if (!allow_wildcard_port) return bad("a port number is needed here");
    e.port = 0;
    return e;
  }
  int value = 0;
  if (port.empty() || !absl::ascii_isdigit(static_cast<unsigned char>(port.front())) ||
      !absl::SimpleAtoi(port, &value) || value < 1 || value > 65535) {
    return bad(absl::StrCat("port '", port, "' is not in 1..65535"));
  }
  e.port = value;
  return e;
}

}  // namespace

bool HasScheme(const std::string& text) {
  const size_t sep = text.find("://");
  if (sep == std::string::npos || sep == 0) return false;
  if (!absl::ascii_isalpha(static_cast<unsigned char>(text[0]))) return false;
  for (size_t i = 1; i < sep; ++i) {
    const char c = text[i];
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '+' && c != '-' && c != '.') {
      return false;
    }
  }
  return true;
}

absl::StatusOr<Endpoint> ParseEndpoint(const std::string& text, bool allow_wildcard_port) {
  const absl::string_view prefix = "tcp://";
  if (!absl::StartsWith(text, prefix)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", text, "' is not a valid endpoint (expected tcp://HOST:PORT): it must start with tcp://"));
  }
  return ParseHostPort(text, text.substr(prefix.size()), allow_wildcard_port, "tcp://HOST:PORT");
}

absl::StatusOr<Endpoint> ParseConnectEndpoint(const std::string& text) {
  constexpr absl::string_view kExpected = "tcp://HOST:PORT or HOST:PORT";
  std::string rest = text;
  if (HasScheme(text)) {
    if (!absl::StartsWith(text, "tcp://")) {
      return absl::InvalidArgumentError(absl::StrCat("'", text, "' is not a valid endpoint (expected ",
                                                     kExpected, "): only tcp:// is supported"));
    }
    rest = text.substr(6);
  }
  absl::StatusOr<Endpoint> e = ParseHostPort(text, rest, /*allow_wildcard_port=*/false, kExpected);
  if (!e.ok()) return e.status();
  if (e->host == "*") {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", text, "' is not a valid endpoint to connect to: '*' is for binding; give the learner's "
        "host name or IP address"));
  }
  return e;
}

std::string WithTcpScheme(const std::string& text, bool allow_at_suffix) {
  if (HasScheme(text)) return text;
  const size_t at = allow_at_suffix ? text.rfind('@') : std::string::npos;
  const std::string address = at == std::string::npos ? text : text.substr(0, at);
  if (!ParseConnectEndpoint(address).ok()) return text;
  return absl::StrCat("tcp://", text);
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
