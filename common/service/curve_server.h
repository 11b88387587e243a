// The learner's side of CURVE (ZeroMQ RFC 26 CurveZMQ, RFC 27 ZAP): a ZAP handler that runs in
// the learner's zmq context (inproc://zeromq.zap.01) and lets in only the client keys of the
// allow-list (common/service/curve_keys.h), plus handshake monitors. A client without a key, with a
// key not on the list or with the wrong server key never completes the handshake: it cannot
// register, gets no config, weights or checkpoint, and cannot deliver a chunk. Every refusal is
// counted and logged (rate-limited per key and reason).
#ifndef AVDRL_COMMON_SERVICE_CURVE_SERVER_H_
#define AVDRL_COMMON_SERVICE_CURVE_SERVER_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/service/curve_keys.h"
#include "common/service/log_limiter.h"
#include "zmq.hpp"

namespace avdrl::service {

// The server side: a ZAP handler checking client keys against an allow-list, plus monitors on the
// server's sockets that log handshakes failing before ZAP is asked (clients without CURVE, or
// using the wrong server key). One thread serves both.
//
// Thread safety: Setup and counts may be called from any thread.
class CurveServer {
 public:
  struct Options {
    CurveKeyPair keys;                // the server's pair
    std::set<std::string> allowed;    // Z85 public keys of the clients let in
    // At most one log line per (reason, key or endpoint) in this interval; the rest are counted.
    std::chrono::milliseconds log_interval{10000};
  };
  struct Counts {
    int64_t accepted = 0;             // ZAP: key on the list
    int64_t refused_key = 0;          // ZAP: a CURVE client whose key is not on the list
    int64_t refused_other = 0;        // ZAP: another mechanism or domain
    int64_t failed_handshakes = 0;    // monitors: the handshake failed before ZAP (no/wrong keys)
  };

  // Binds the ZAP handler in `context` and starts the thread. AlreadyExists when the context
  // already has a ZAP handler; InvalidArgument for malformed keys or an empty allow-list.
  // `context` must outlive the server.
  static absl::StatusOr<std::unique_ptr<CurveServer>> Start(zmq::context_t* context, Options options);

  // Stops the thread, once the monitors of the sockets passed to Setup have reported their sockets'
  // end (at most 10 s: libzmq destroys a closed socket after its linger, and blocks on a monitor
  // nobody reads). REQUIRES: every socket passed to Setup is closed; a CURVE server socket without
  // its ZAP handler may let clients in unauthenticated (Setup also sets the draft
  // ZMQ_ZAP_ENFORCE_DOMAIN, which Debian 12's libzmq accepts and which refuses them instead, but do
  // not rely on it).
  ~CurveServer();

  // Makes `socket` a CURVE server in the ZAP domain and attaches a handshake monitor. Call before
  // bind, on the thread that owns the socket.
  void Setup(zmq::socket_t& socket);

  // The same as a SocketSetup (captures `this`, which must outlive its use).
  SocketSetup AsSocketSetup();

  Counts counts() const;

 private:
  CurveServer(zmq::context_t* context, Options options);
  void Run();
  void HandleZap();
  // False once the monitored socket is closed.
  bool HandleMonitor(zmq::socket_t& monitor);
  bool HandleMonitorEvent(const zmq::message_t& event, const zmq::message_t& endpoint);
  bool ShouldLog(const std::string& key);

  zmq::context_t* const context_;
  const Options options_;
  std::string secret_binary_, public_binary_;  // 32 bytes each
  std::unique_ptr<zmq::socket_t> zap_;         // REP, used by the thread only
  std::atomic<bool> stop_{false};
  std::thread thread_;

  mutable std::mutex mu_;
  // Guarded by mu_:
  std::vector<std::unique_ptr<zmq::socket_t>> new_monitors_;  // handed to the thread
  LogLimiter log_limiter_{1, options_.log_interval};  // one line per kind per log_interval
  Counts counts_;
  int next_monitor_ = 0;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_CURVE_SERVER_H_
