// The metrics/health HTTP server, scraped with libcurl.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <vector>

#include "common/service/metrics_http.h"

#include <atomic>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "prometheus/metric_family.h"
#include "tests/common/service/http_client.h"

namespace avdrl::service {
namespace {

using ::testing::HasSubstr;
using testing::HttpGet;

class FakeCollectable : public prometheus::Collectable {
 public:
  std::vector<prometheus::MetricFamily> Collect() const override {
    ++scrapes;
    prometheus::MetricFamily f{"avdrl_test_value", "A test value.", prometheus::MetricType::Gauge, {}};
    prometheus::ClientMetric m;
    m.label = {{"kind", "x"}};
    m.gauge.value = 2.5;
    f.metric.push_back(m);
    return {f};
  }
  mutable std::atomic<int> scrapes{0};
};

TEST(ParseHttpBindTest, AcceptsTheUsualForms) {
  EXPECT_EQ(ParseHttpBind("127.0.0.1:9100")->port, 9100);
  EXPECT_EQ(ParseHttpBind("0.0.0.0:0")->host, "0.0.0.0");
  EXPECT_EQ(ParseHttpBind(":9100")->host, "0.0.0.0");
  EXPECT_EQ(ParseHttpBind("*:9100")->host, "0.0.0.0");
  EXPECT_EQ(ParseHttpBind("http://localhost:9100/")->host, "127.0.0.1");
}

TEST(ParseHttpBindTest, NamesWhatIsWrong) {
  absl::StatusOr<HttpBind> b = ParseHttpBind("9100");
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(b.status().message()), HasSubstr("missing :PORT"));
  b = ParseHttpBind("learner:9100");
  EXPECT_THAT(std::string(b.status().message()), HasSubstr("'learner' is not an IPv4 address"));
  b = ParseHttpBind("127.0.0.1:70000");
  EXPECT_THAT(std::string(b.status().message()), HasSubstr("not in 0..65535"));
}

TEST(MetricsHttpServerTest, ServesMetricsHealthAndReadiness) {
  auto fake = std::make_shared<FakeCollectable>();
  std::atomic<bool> healthy{true}, ready{false};
  MetricsHttpServer::Options o;
  o.bind = "127.0.0.1:0";
  o.collectables = {fake};
  o.health = [&] { return healthy ? HealthCheck{} : HealthCheck{false, "stuck for 700 s"}; };
  o.ready = [&] { return ready ? HealthCheck{} : HealthCheck{false, "starting"}; };
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> s = MetricsHttpServer::Start(o);
  ASSERT_TRUE(s.ok()) << s.status();
  const std::string url = (*s)->Url();
  EXPECT_GT((*s)->port(), 0);

  testing::HttpResponse r = HttpGet(url + kMetricsPath);
  ASSERT_EQ(r.code, 200) << r.error;
  EXPECT_THAT(r.body, HasSubstr("# TYPE avdrl_test_value gauge"));
  EXPECT_EQ(testing::Sample(testing::ParsePrometheus(r.body), "avdrl_test_value{kind=\"x\"}"), 2.5) << r.body;
  EXPECT_EQ(fake->scrapes.load(), 1);

  r = HttpGet(url + kHealthPath);
  EXPECT_EQ(r.code, 200);
  EXPECT_EQ(r.body, "ok\n");
  r = HttpGet(url + kReadyPath);
  EXPECT_EQ(r.code, 503);
  EXPECT_EQ(r.body, "starting\n");
  ready = true;
  EXPECT_EQ(HttpGet(url + kReadyPath).code, 200);
  healthy = false;
  r = HttpGet(url + kHealthPath);
  EXPECT_EQ(r.code, 503);
  EXPECT_THAT(r.body, HasSubstr("stuck for 700 s"));
  EXPECT_EQ(HttpGet(url + "/nothing-here").code, 404);
}

// Idle connections (opened, no request) once took both of civetweb's workers, so /healthz timed
// out and a liveness probe would have restarted a healthy learner.
TEST(MetricsHttpServerTest, IdleConnectionsDoNotStarveHealthChecks) {
  MetricsHttpServer::Options o;
  o.bind = "127.0.0.1:0";
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> s = MetricsHttpServer::Start(o);
  ASSERT_TRUE(s.ok()) << s.status();
  std::vector<int> idle;
  for (int i = 0; i < 5; ++i) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>((*s)->port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    idle.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the workers pick them up
  const testing::HttpResponse r = HttpGet((*s)->Url() + kHealthPath, /*timeout_ms=*/1000);
  EXPECT_EQ(r.code, 200) << r.error;
  for (int fd : idle) close(fd);
}

TEST(MetricsHttpServerTest, ABusyPortIsUnavailable) {
  MetricsHttpServer::Options o;
  o.bind = "127.0.0.1:0";
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> first = MetricsHttpServer::Start(o);
  ASSERT_TRUE(first.ok()) << first.status();
  o.bind = absl::StrCat("127.0.0.1:", (*first)->port());
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> second = MetricsHttpServer::Start(o);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr(o.bind));
}

TEST(MetricsHttpServerTest, AStoppedServerNoLongerAnswers) {
  MetricsHttpServer::Options o;
  o.bind = "127.0.0.1:0";
  absl::StatusOr<std::unique_ptr<MetricsHttpServer>> s = MetricsHttpServer::Start(o);
  ASSERT_TRUE(s.ok()) << s.status();
  const std::string url = (*s)->Url() + kHealthPath;
  ASSERT_EQ(HttpGet(url).code, 200);
  s->reset();
  EXPECT_EQ(HttpGet(url).code, 0);
}

}  // namespace
}  // namespace avdrl::service
