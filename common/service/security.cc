#include "common/service/security.h"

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

constexpr size_t kZ85KeyLength = 40;     // characters
constexpr size_t kBinaryKeyLength = 32;  // bytes
// The ZAP endpoint libzmq asks (RFC 27), in the server socket's own context.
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

absl::StatusOr<std::string> DecodeZ85(const std::string& z85, const std::string& what) {
  if (absl::Status s = ValidateZ85Key(z85, what); !s.ok()) return s;
  std::string out(kBinaryKeyLength, '\0');
  zmq_z85_decode(reinterpret_cast<uint8_t*>(out.data()), z85.c_str());
  return out;
}

std::string EncodeZ85(const void* data, size_t size) {
  std::string out(size * 5 / 4 + 1, '\0');
  zmq_z85_encode(out.data(), static_cast<const uint8_t*>(data), size);
  out.resize(size * 5 / 4);
  return out;
}

// The value of `name = "..."` on a certificate line, or empty.
std::string CertValue(absl::string_view line, absl::string_view name) {
  line = absl::StripAsciiWhitespace(line);
  if (!absl::StartsWith(line, name)) return "";
  line.remove_prefix(name.size());
  line = absl::StripLeadingAsciiWhitespace(line);
  if (!absl::StartsWith(line, "=")) return "";
  line.remove_prefix(1);
  line = absl::StripAsciiWhitespace(line);
  if (line.size() >= 2 && line.front() == '"' && line.back() == '"') {
    line = line.substr(1, line.size() - 2);
  }
  return std::string(line);
}

// Writes `contents` to `path` through a temporary file with `mode`, fsync and rename.
std::string Now() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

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

bool CurveAvailable() { return zmq_has("curve") == 1; }

absl::StatusOr<CurveKeyPair> GenerateCurveKeyPair() {
  if (!CurveAvailable()) {
    return absl::UnimplementedError("this libzmq was built without CURVE support (libsodium)");
  }
  char pub[kZ85KeyLength + 1] = {0}, sec[kZ85KeyLength + 1] = {0};
  if (zmq_curve_keypair(pub, sec) != 0) {
    return absl::InternalError(absl::StrCat("zmq_curve_keypair failed: ", zmq_strerror(zmq_errno())));
  }
  return CurveKeyPair{pub, sec};
}

absl::Status ValidateZ85Key(const std::string& z85, const std::string& what) {
  static constexpr absl::string_view kAlphabet =
      "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
  if (z85.size() != kZ85KeyLength) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": a CURVE key is ", kZ85KeyLength,
                                                   " Z85 characters, got ", z85.size()));
  }
  for (char c : z85) {
    if (kAlphabet.find(c) == absl::string_view::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": '", std::string(1, c), "' is not a Z85 character"));
    }
  }
  uint8_t out[kBinaryKeyLength];
  if (zmq_z85_decode(out, z85.c_str()) == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a valid Z85 key"));
  }
  return absl::OkStatus();
}

absl::Status ValidateKeyPrefix(const std::string& prefix) {
  const std::string name = std::filesystem::path(prefix).filename().string();
  if (name.empty() || name == "." || name == "..") {
    return absl::InvalidArgumentError(absl::StrCat(
        "key prefix '", prefix, "' names no file: give a path without extension, e.g. keys/learner"));
  }
  return absl::OkStatus();
}

absl::Status WriteKeyFiles(const CurveKeyPair& keys, const std::string& prefix, bool overwrite) {
  if (absl::Status s = ValidateKeyPrefix(prefix); !s.ok()) return s;
  if (absl::Status s = ValidateZ85Key(keys.public_key, "public key"); !s.ok()) return s;
  if (absl::Status s = ValidateZ85Key(keys.secret_key, "secret key"); !s.ok()) return s;
  const std::string key_path = prefix + ".key", pub_path = prefix + ".pub";
  for (const std::string& p : {key_path, pub_path}) {
    if (!overwrite && std::filesystem::exists(p)) {
      return absl::AlreadyExistsError(absl::StrCat("'", p, "' exists; remove it or pass --force"));
    }
  }
  const std::string header = absl::StrCat("#   ****  Generated on ", Now(), " by avdrl-keygen  ****\n");
  const std::string secret = absl::StrCat(
      header,
      "#   ZeroMQ CURVE **Secret** Certificate\n"
      "#   DO NOT PROVIDE THIS FILE TO OTHER USERS nor change its permissions.\n\n"
      "metadata\ncurve\n    public-key = \"", keys.public_key, "\"\n    secret-key = \"",
      keys.secret_key, "\"\n");
  const std::string pub = absl::StrCat(header,
                                       "#   ZeroMQ CURVE Public Certificate\n"
                                       "#   Exchange securely, or use a secure mechanism to verify the contents\n"
                                       "#   of this file after exchange. Store public certificates in your home\n"
                                       "#   directory, in the .curve subdirectory.\n\n"
                                       "metadata\ncurve\n    public-key = \"",
                                       keys.public_key, "\"\n");
  if (absl::Status s = WriteFileAtomic(key_path, secret, 0600); !s.ok()) return s;
  return WriteFileAtomic(pub_path, pub, 0644);
}

absl::StatusOr<CurveKeyPair> ReadKeyPairFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  CurveKeyPair keys;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    if (std::string v = CertValue(line, "public-key"); !v.empty()) keys.public_key = v;
    if (std::string v = CertValue(line, "secret-key"); !v.empty()) keys.secret_key = v;
  }
  if (keys.secret_key.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", path, "' holds no secret-key line: pass the NAME.key file avdrl-keygen wrote, not NAME.pub"));
  }
  if (absl::Status s = ValidateZ85Key(keys.secret_key, absl::StrCat(path, ": secret-key")); !s.ok()) {
    return s;
  }
  // The public key follows from the secret one; derive it rather than trust the file.
  char pub[kZ85KeyLength + 1] = {0};
  if (zmq_curve_public(pub, keys.secret_key.c_str()) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "': cannot derive the public key: ",
                                                   zmq_strerror(zmq_errno())));
  }
  if (!keys.public_key.empty() && keys.public_key != pub) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path, "': its public-key does not belong to its secret-key"));
  }
  keys.public_key = pub;
  // As ssh does with private keys: a secret key others can read or anyone else can write is
  // refused. Group read is allowed only on a file this process does not own: a secret mounted by
  // the platform (Kubernetes mounts Secrets root-owned, readable through the pod's fsGroup).
  struct stat st{};
  if (stat(path.c_str(), &st) != 0) {
    return absl::NotFoundError(absl::StrCat("cannot stat '", path, "': ", std::strerror(errno)));
  }
  const unsigned mode = st.st_mode & 0777;
  const bool others = (mode & 0007) != 0, writable = (mode & 0022) != 0;
  const bool group_read = (mode & 0040) != 0 && st.st_uid == geteuid();
  if (others || writable || group_read) {
    return absl::PermissionDeniedError(absl::StrFormat(
        "the secret key file '%s' has mode %04o: %s can %s it; chmod 600 it", path, mode,
        others ? "other users" : "its group", writable ? "write" : "read"));
  }
  return keys;
}

absl::StatusOr<std::string> ReadPublicKeyFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::string key;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    if (std::string v = CertValue(line, "public-key"); !v.empty()) key = v;
  }
  if (key.empty()) key = std::string(absl::StripAsciiWhitespace(*text));  // a bare Z85 key
  if (absl::Status s = ValidateZ85Key(key, absl::StrCat(path, ": public key")); !s.ok()) return s;
  return key;
}

absl::StatusOr<std::set<std::string>> ReadAllowList(const std::string& path) {
  std::set<std::string> keys;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
      const std::string name = entry.path().filename().string();
      if (absl::StartsWith(name, ".") || !absl::EndsWith(name, ".pub")) continue;
      files.push_back(entry.path().string());
    }
    if (ec) return absl::InternalError(absl::StrCat("cannot list '", path, "': ", ec.message()));
    std::sort(files.begin(), files.end());
    for (const std::string& f : files) {
      absl::StatusOr<std::string> k = ReadPublicKeyFile(f);
      if (!k.ok()) return k.status();
      keys.insert(*k);
    }
  } else {
    absl::StatusOr<std::string> text = ReadFile(path);
    if (!text.ok()) return text.status();
    int line_no = 0;
    for (absl::string_view line : absl::StrSplit(*text, '\n')) {
      ++line_no;
      line = absl::StripAsciiWhitespace(line);
      if (line.empty() || absl::StartsWith(line, "#") || line == "metadata" || line == "curve") continue;
      std::string key = CertValue(line, "public-key");
      if (key.empty()) key = std::string(line);
      if (absl::Status s = ValidateZ85Key(key, absl::StrCat(path, ":", line_no)); !s.ok()) return s;
      keys.insert(key);
    }
  }
  if (keys.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the allow-list '", path, "' holds no public key (a folder needs NAME.pub files)"));
  }
  return keys;
}

SocketSetup CurveClientSetup(const CurveKeyPair& client, const std::string& server_public_key) {
  return [client, server_public_key](zmq::socket_t& socket) {
    socket.set(zmq::sockopt::curve_serverkey, server_public_key);
    socket.set(zmq::sockopt::curve_publickey, client.public_key);
    socket.set(zmq::sockopt::curve_secretkey, client.secret_key);
  };
}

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
