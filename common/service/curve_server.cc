#include "common/service/curve_server.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/service/endpoint.h"
#include "common/util/files.h"
#include "spdlog/spdlog.h"

namespace avdrl::service {
namespace {


using Clock = std::chrono::steady_clock;

// The ZAP endpoint libzmq asks (RFC 27), in the server socket's own context.
constexpr size_t kBinaryKeyLength = 32;  // bytes of a CURVE key
constexpr char kZapEndpoint[] = "inproc://zeromq.zap.01";
constexpr char kZapVersion[] = "1.0";
// How long the security thread's poll waits: bounds the delay of shutdown and of new monitors.
constexpr std::chrono::milliseconds kPoll{50};
// Monitor events handled per monitor per loop iteration.
constexpr int kMonitorBurst = 64;
// How long a stopping server waits for its monitored sockets to be destroyed (their linger).
constexpr std::chrono::seconds kStopWait{10};
// libzmq's draft option ZMQ_ZAP_ENFORCE_DOMAIN (zmq.h, ZMQ_BUILD_DRAFT_API): when the library
// knows it, a missing ZAP handler refuses clients instead of letting them in.
constexpr int kZapEnforceDomain = 93;
// Monitor events: a handshake that failed, and the monitor's end (its socket was closed).
constexpr int kMonitorEvents = ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                               ZMQ_EVENT_HANDSHAKE_FAILED_AUTH | ZMQ_EVENT_MONITOR_STOPPED;

const char* SocketName(int type) {
  switch (type) {
    case ZMQ_PULL: return "trajectory";
    case ZMQ_PUB: return "weights";
    case ZMQ_ROUTER: return "control";
    default: return "socket";
  }
}

std::string ProtocolErrorName(uint32_t value) {
  switch (value) {
    case ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH:
      return "the client does not use CURVE (no key configured)";
    case ZMQ_PROTOCOL_ERROR_ZMTP_CRYPTOGRAPHIC:
      return "CURVE decryption failed (the client uses another server key)";
    case ZMQ_PROTOCOL_ERROR_ZMTP_MALFORMED_COMMAND_HELLO:
      return "malformed CURVE HELLO (wrong server key, or not a CURVE client)";
    default:
      return absl::StrFormat("ZMTP protocol error 0x%08x", value);
  }
}

}  // namespace

// ---- CurveServer ---------------------------------------------------------------------------------

absl::StatusOr<std::unique_ptr<CurveServer>> CurveServer::Start(zmq::context_t* context, Options options) {
  if (!CurveAvailable()) {
    return absl::UnimplementedError("this libzmq was built without CURVE support (libsodium)");
  }
  absl::StatusOr<std::string> secret = DecodeZ85(options.keys.secret_key, "the server's secret key");
  if (!secret.ok()) return secret.status();
  absl::StatusOr<std::string> pub = DecodeZ85(options.keys.public_key, "the server's public key");
  if (!pub.ok()) return pub.status();
  if (options.allowed.empty()) {
    return absl::InvalidArgumentError("the allow-list of client keys is empty: nobody could connect");
  }
  for (const std::string& k : options.allowed) {
    if (absl::Status s = ValidateZ85Key(k, "allow-list entry"); !s.ok()) return s;
  }
  std::unique_ptr<CurveServer> server(new CurveServer(context, std::move(options)));
  server->secret_binary_ = *secret;
  server->public_binary_ = *pub;
  server->zap_ = std::make_unique<zmq::socket_t>(*context, zmq::socket_type::rep);
  SetLinger(*server->zap_, std::chrono::milliseconds(0));
  try {
    server->zap_->bind(kZapEndpoint);
  } catch (const zmq::error_t& e) {
    return absl::AlreadyExistsError(
        absl::StrCat("cannot bind the ZAP handler at ", kZapEndpoint, ": ", e.what()));
  }
  server->thread_ = std::thread([s = server.get()] { s->Run(); });
  return server;
}

CurveServer::CurveServer(zmq::context_t* context, Options options)
    : context_(context), options_(std::move(options)) {}

CurveServer::~CurveServer() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& m : new_monitors_) m->close();
  new_monitors_.clear();
  if (zap_) zap_->close();
}

void CurveServer::Setup(zmq::socket_t& socket) {
  socket.set(zmq::sockopt::curve_server, 1);
  socket.set(zmq::sockopt::curve_secretkey, secret_binary_);
  socket.set(zmq::sockopt::curve_publickey, public_binary_);
  socket.set(zmq::sockopt::zap_domain, kZapDomain);
  const int enforce = 1;
  (void)zmq_setsockopt(socket.handle(), kZapEnforceDomain, &enforce, sizeof(enforce));  // draft option
  std::lock_guard<std::mutex> lock(mu_);
  const std::string endpoint = absl::StrCat("inproc://avdrl-curve-monitor-", next_monitor_++, "-",
                                            reinterpret_cast<uintptr_t>(this));
  if (zmq_socket_monitor(socket.handle(), endpoint.c_str(), kMonitorEvents) != 0) {
    spdlog::warn("curve: cannot monitor a {} socket: {}", SocketName(socket.get(zmq::sockopt::type)),
                 zmq_strerror(zmq_errno()));
    return;
  }
  // Connected here, before the socket binds, so that no event is missed; the thread takes it over.
  auto monitor = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::pair);
  SetLinger(*monitor, std::chrono::milliseconds(0));
  monitor->connect(endpoint);
  new_monitors_.push_back(std::move(monitor));
}

SocketSetup CurveServer::AsSocketSetup() {
  return [this](zmq::socket_t& s) { Setup(s); };
}

CurveServer::Counts CurveServer::counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counts_;
}

bool CurveServer::ShouldLog(const std::string& key) {
  // REQUIRES: mu_ held.
  return log_limiter_.Allow(key, Clock::now());
}

void CurveServer::HandleZap() {
  std::vector<zmq::message_t> frames;
  while (true) {
    zmq::message_t frame;
    if (!TryRecv(*zap_, &frame)) break;
    const bool more = frame.more();
    frames.push_back(std::move(frame));
    if (!more) break;
  }
  if (frames.empty()) return;
  auto str = [&](size_t i) { return i < frames.size() ? frames[i].to_string() : std::string(); };
  // RFC 27: version, request id, domain, address, identity, mechanism, credentials...
  const std::string version = str(0), request_id = str(1), domain = str(2), address = str(3),
                    mechanism = str(5);
  std::string code = "400", text, user;
  std::string client_key;
  if (frames.size() >= 7 && mechanism == "CURVE" && frames[6].size() == kBinaryKeyLength) {
    client_key = EncodeZ85(frames[6].data(), frames[6].size());
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (version != kZapVersion || frames.size() < 6) {
      code = "500";
      text = "malformed ZAP request";
      ++counts_.refused_other;
      if (ShouldLog("zap-malformed")) spdlog::warn("curve: malformed ZAP request ({} frames)", frames.size());
    } else if (domain != kZapDomain || mechanism != "CURVE" || client_key.empty()) {
      text = "CURVE in domain avdrl required";
      ++counts_.refused_other;
      if (ShouldLog(absl::StrCat("zap-mech-", address, mechanism, domain))) {
        spdlog::warn("curve: refused a {} client from {} (domain '{}'): only CURVE clients with an allowed "
                     "key are served",
                     mechanism, address, domain);
      }
    } else if (options_.allowed.count(client_key) == 0) {
      text = "client key not allowed";
      ++counts_.refused_key;
      if (ShouldLog(absl::StrCat("zap-key-", client_key))) {
        spdlog::warn("curve: refused a client from {}: public key {} is not on the allow-list (it gets "
                     "no config, weights or checkpoints; {} refusals so far)",
                     address, client_key, counts_.refused_key);
      }
    } else {
      code = "200";
      text = "OK";
      user = client_key;
      ++counts_.accepted;
    }
  }
  // The reply: version, request id, status code, status text, user id, metadata.
  const std::string parts[] = {kZapVersion, request_id, code, text, user, ""};
  for (size_t i = 0; i < 6; ++i) {
    zmq::message_t m(parts[i].data(), parts[i].size());
    if (!TrySend(*zap_, m, i + 1 < 6)) {
      spdlog::warn("curve: could not send a ZAP reply");
      return;
    }
  }
}

bool CurveServer::HandleMonitor(zmq::socket_t& monitor) {
  // Drained in bursts: libzmq's I/O thread blocks once a monitor's queue (1000 events) is full.
  for (int k = 0; k < kMonitorBurst; ++k) {
    zmq::message_t event, endpoint;
    if (!TryRecv(monitor, &event)) return true;
    if (event.more()) TryRecv(monitor, &endpoint);
    if (!HandleMonitorEvent(event, endpoint)) return false;
  }
  return true;
}

bool CurveServer::HandleMonitorEvent(const zmq::message_t& event, const zmq::message_t& endpoint) {
  if (event.size() < 6) return true;
  uint16_t id = 0;
  uint32_t value = 0;
  std::memcpy(&id, event.data(), sizeof(id));
  std::memcpy(&value, static_cast<const char*>(event.data()) + 2, sizeof(value));
  if (id == ZMQ_EVENT_MONITOR_STOPPED) return false;  // its socket was closed
  if (id == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) return true;  // a ZAP refusal, logged by HandleZap
  const std::string where = endpoint.to_string();
  // A client without keys (NULL mechanism) is reported either way: as a mechanism mismatch when
  // this side reads the client's greeting first, or as a broken pipe / reset when the client saw
  // the mismatch first and hung up while this side was still writing its greeting.
  const bool hung_up = id == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL &&
                       (static_cast<int>(value) == EPIPE || static_cast<int>(value) == ECONNRESET);
  const std::string why =
      id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL
          ? ProtocolErrorName(value)
          : hung_up ? absl::StrCat("the client hung up during the handshake (",
                                   zmq_strerror(static_cast<int>(value)),
                                   "; a client without CURVE keys does this)")
                    : absl::StrCat("handshake failed (", zmq_strerror(static_cast<int>(value)), ")");
  std::lock_guard<std::mutex> lock(mu_);
  ++counts_.failed_handshakes;
  if (ShouldLog(absl::StrCat("hs-", where, "-", value))) {
    spdlog::warn("curve: refused a connection on {}: {} ({} failed handshakes so far)", where, why,
                 counts_.failed_handshakes);
  }
  return true;
}

void CurveServer::Run() {
  std::vector<std::unique_ptr<zmq::socket_t>> monitors;
  std::optional<Clock::time_point> stop_deadline;
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (auto& m : new_monitors_) monitors.push_back(std::move(m));
      new_monitors_.clear();
    }
    // Stopping: keep reading until every monitored socket is gone. libzmq's reaper sends a
    // socket's last monitor event when it destroys it (after its linger), and blocks on a monitor
    // nobody reads, which would hang the context's termination.
    if (stop_ && !stop_deadline) stop_deadline = Clock::now() + kStopWait;
    if (stop_deadline && (monitors.empty() || Clock::now() > *stop_deadline)) break;
    std::vector<zmq::pollitem_t> items;
    items.push_back({zap_->handle(), 0, ZMQ_POLLIN, 0});
    for (auto& m : monitors) items.push_back({m->handle(), 0, ZMQ_POLLIN, 0});
    Poll(items.data(), items.size(), kPoll);
    if (items[0].revents & ZMQ_POLLIN) HandleZap();
    std::vector<std::unique_ptr<zmq::socket_t>> live;
    for (size_t i = 0; i < monitors.size(); ++i) {
      if ((items[i + 1].revents & ZMQ_POLLIN) && !HandleMonitor(*monitors[i])) {
        monitors[i]->close();
        continue;
      }
      live.push_back(std::move(monitors[i]));
    }
    monitors = std::move(live);
  }
  if (!monitors.empty()) {
    spdlog::warn("curve: {} monitored socket(s) still open when the ZAP handler stopped", monitors.size());
  }
  for (auto& m : monitors) m->close();
}

}  // namespace avdrl::service
