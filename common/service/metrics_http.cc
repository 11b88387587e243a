#include "common/service/metrics_http.h"

#include <arpa/inet.h>

#include <algorithm>
#include <sstream>

#include "CivetServer.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "prometheus/metric_family.h"
#include "prometheus/text_serializer.h"

namespace avdrl::service {
namespace {

constexpr char kTextFormat[] = "text/plain; version=0.0.4; charset=utf-8";

void Respond(mg_connection* conn, int code, const char* reason, const char* type, const std::string& body) {
  mg_printf(conn,
            "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-cache\r\n"
            "Connection: close\r\n\r\n",
            code, reason, type, body.size());
  mg_write(conn, body.data(), body.size());
}

class MetricsHandler : public CivetHandler {
 public:
  explicit MetricsHandler(std::vector<std::shared_ptr<const prometheus::Collectable>> c)
      : collectables_(std::move(c)) {}
  bool handleGet(CivetServer*, mg_connection* conn) override {
    std::vector<prometheus::MetricFamily> families;
    for (const auto& c : collectables_) {
      for (auto& f : c->Collect()) families.push_back(std::move(f));
    }
    std::ostringstream out;
    prometheus::TextSerializer().Serialize(out, families);
    Respond(conn, 200, "OK", kTextFormat, out.str());
    return true;
  }

 private:
  const std::vector<std::shared_ptr<const prometheus::Collectable>> collectables_;
};

class CheckHandler : public CivetHandler {
 public:
  CheckHandler(std::function<HealthCheck()> check, std::string ok_text)
      : check_(std::move(check)), ok_text_(std::move(ok_text)) {}
  bool handleGet(CivetServer*, mg_connection* conn) override {
    const HealthCheck h = check_ ? check_() : HealthCheck{};
    if (h.ok) {
      Respond(conn, 200, "OK", "text/plain; charset=utf-8", ok_text_ + "\n");
    } else {
      Respond(conn, 503, "Service Unavailable", "text/plain; charset=utf-8", h.message + "\n");
    }
    return true;
  }

 private:
  const std::function<HealthCheck()> check_;
  const std::string ok_text_;
};

}  // namespace

struct MetricsHttpServer::Handlers {
  std::unique_ptr<MetricsHandler> metrics;
  std::unique_ptr<CheckHandler> health, ready;
};

absl::StatusOr<HttpBind> ParseHttpBind(const std::string& text) {
  auto bad = [&](const std::string& why) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", text, "' is not a valid HTTP bind address (expected HOST:PORT): ", why));
  };
  std::string rest = text;
  if (absl::StartsWith(rest, "http://")) rest = rest.substr(7);
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos) return bad("missing :PORT");
  HttpBind b;
  b.host = rest.substr(0, colon);
  if (b.host.empty() || b.host == "*") b.host = "0.0.0.0";
  if (b.host == "localhost") b.host = "127.0.0.1";
  in_addr addr{};
  if (inet_pton(AF_INET, b.host.c_str(), &addr) != 1) {
    return bad(absl::StrCat("'", b.host, "' is not an IPv4 address"));
  }
  if (!absl::SimpleAtoi(rest.substr(colon + 1), &b.port) || b.port < 0 || b.port > 65535) {
    return bad(absl::StrCat("port '", rest.substr(colon + 1), "' is not in 0..65535"));
  }
  return b;
}

absl::StatusOr<std::unique_ptr<MetricsHttpServer>> MetricsHttpServer::Start(Options options) {
  absl::StatusOr<HttpBind> bind = ParseHttpBind(options.bind);
  if (!bind.ok()) return bind.status();
  std::unique_ptr<MetricsHttpServer> s(new MetricsHttpServer());
  s->host_ = bind->host;
  s->handlers_ = std::make_unique<Handlers>();
  s->handlers_->metrics = std::make_unique<MetricsHandler>(std::move(options.collectables));
  s->handlers_->health = std::make_unique<CheckHandler>(std::move(options.health), "ok");
  s->handlers_->ready = std::make_unique<CheckHandler>(std::move(options.ready), "ready");
  const std::vector<std::string> civet = {
      "listening_ports", absl::StrCat(bind->host, ":", bind->port),
      "num_threads", std::to_string(std::max(1, options.threads)),
      "request_timeout_ms", std::to_string(std::max(100, options.request_timeout_ms)),
      "enable_keep_alive", "no",
  };
  try {
    s->server_ = std::make_unique<CivetServer>(civet);
  } catch (const CivetException& e) {
    return absl::UnavailableError(
        absl::StrCat("cannot serve metrics on ", bind->host, ":", bind->port, ": ", e.what()));
  }
  const std::vector<int> ports = s->server_->getListeningPorts();
  if (ports.empty()) {
    return absl::UnavailableError(absl::StrCat("metrics server on ", options.bind, " listens on no port"));
  }
  s->port_ = ports[0];
  // Anything else gets civetweb's own 404 (there is no document root).
  s->server_->addHandler(kMetricsPath, s->handlers_->metrics.get());
  s->server_->addHandler(kHealthPath, s->handlers_->health.get());
  s->server_->addHandler(kReadyPath, s->handlers_->ready.get());
  return s;
}

MetricsHttpServer::~MetricsHttpServer() {
  if (server_) server_->close();  // joins civetweb's threads before the handlers go away
  server_.reset();
}

std::string MetricsHttpServer::Url() const {
  return absl::StrCat("http://", host_ == "0.0.0.0" ? std::string("127.0.0.1") : host_, ":", port_);
}

}  // namespace avdrl::service
