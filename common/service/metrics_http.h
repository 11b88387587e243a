// MetricsHttpServer: the HTTP endpoint of a learner or actor for Prometheus and for health probes.
//
//   GET /metrics  the collectables' samples in Prometheus' text exposition format (0.0.4)
//   GET /healthz  liveness: 200 "ok", or 503 and the reason (Kubernetes restarts the process)
//   GET /readyz   readiness: 200 "ready", or 503 and the reason
//   anything else 404 (civetweb's)
//
// Served by civetweb (Debian's libcivetweb, which prometheus-cpp's own exposer uses) on its own
// threads; metrics are read at scrape time from thread-safe collectables.
#ifndef AVDRL_COMMON_SERVICE_METRICS_HTTP_H_
#define AVDRL_COMMON_SERVICE_METRICS_HTTP_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "prometheus/collectable.h"

class CivetServer;

namespace avdrl::service {

inline constexpr char kMetricsPath[] = "/metrics";
inline constexpr char kHealthPath[] = "/healthz";
inline constexpr char kReadyPath[] = "/readyz";

struct HealthCheck {
  bool ok = true;
  std::string message;  // why not, when !ok
};

struct HttpBind {
  std::string host;  // an IPv4 address; 0.0.0.0 for every interface
  int port = 0;      // 0: any free port
};

// Parses "HOST:PORT", ":PORT", "*:PORT" or "http://HOST:PORT" (HOST an IPv4 address, "*" or
// "localhost"; PORT 0..65535). InvalidArgument naming the text and what is wrong.
absl::StatusOr<HttpBind> ParseHttpBind(const std::string& text);

class MetricsHttpServer {
 public:
  struct Options {
    std::string bind;  // see ParseHttpBind
    std::vector<std::shared_ptr<const prometheus::Collectable>> collectables;
    std::function<HealthCheck()> health;  // null: always healthy
    std::function<HealthCheck()> ready;   // null: always ready
    // civetweb worker threads. A connection that sends no request holds one for up to
    // request_timeout_ms, so a few idle clients must not use them all (a liveness probe that
    // cannot get through would restart a healthy learner).
    int threads = 8;
    int request_timeout_ms = 2000;
  };

  // Binds and starts serving. InvalidArgument for a bad bind, Unavailable when the address cannot
  // be bound (naming it). The functions in `options` are called on civetweb's threads.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(Options options);

  // Stops serving; requests in progress finish first.
  ~MetricsHttpServer();

  int port() const { return port_; }
  const std::string& host() const { return host_; }
  std::string Url() const;  // http://host:port (127.0.0.1 for a wildcard bind)

 private:
  struct Handlers;
  MetricsHttpServer() = default;

  std::string host_;
  int port_ = 0;
  std::unique_ptr<Handlers> handlers_;
  std::unique_ptr<CivetServer> server_;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_METRICS_HTTP_H_
