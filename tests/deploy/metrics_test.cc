// Prometheus endpoints of a real learner and real actors, scraped over HTTP while they train; and
// the Grafana dashboard / alert rules in deploy/monitoring/ checked against what they serve.
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/service/endpoint.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/service/http_client.h"
#include "tests/deploy/deploy_util.h"
#include "yaml-cpp/yaml.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::Bin;
using testing::FreePort;
using testing::HttpGet;
using testing::Process;
using testing::Sample;
using testing::WaitUntil;

// Every avdrl_* metric name in a PromQL expression: "avdrl_" and the [a-z0-9_] characters after
// it (a scan, not std::regex: GCC 12 warns inside <regex> under the sanitizers, and CI uses -Werror).
std::set<std::string> MetricsIn(const std::string& expr) {
  std::set<std::string> out;
  const std::string prefix = "avdrl_";
  auto name_char = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'; };
  size_t pos = expr.find(prefix);
  while (pos != std::string::npos) {
    size_t end = pos + prefix.size();
    while (end < expr.size() && name_char(expr[end])) ++end;
    if (end > pos + prefix.size()) {
      out.insert(expr.substr(pos, end - pos));
      pos = expr.find(prefix, end);
    } else {
      pos = expr.find(prefix, pos + 1);
    }
  }
  return out;
}

void CollectExprs(const YAML::Node& n, std::vector<std::string>* out) {
  if (n.IsMap()) {
    for (const auto& kv : n) {
      const std::string key = kv.first.as<std::string>();
      if ((key == "expr" || key == "query" || key == "definition") && kv.second.IsScalar()) {
        out->push_back(kv.second.as<std::string>());
      } else {
        CollectExprs(kv.second, out);
      }
    }
  } else if (n.IsSequence()) {
    for (const auto& c : n) CollectExprs(c, out);
  }
}

class MetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("avdrl_metrics");
    for (int& p : ports_) p = FreePort();
    testing::WriteText(
        Path("c.pbtxt"),
        absl::StrCat("sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
                     "model { architecture: ARCH_MLP }\nppo { num_epochs: 2 }\n"
                     "train { seed: 4 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000 checkpoint_every_updates: 3 }\n"
                     "learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 "
                     "trajectory_bind: \"tcp://127.0.0.1:", ports_[0], "\" weights_bind: \"tcp://127.0.0.1:", ports_[1],
                     "\" control_bind: \"tcp://127.0.0.1:", ports_[2], "\" metrics_bind: \"127.0.0.1:", ports_[3],
                     "\" }\n"));
  }
  void TearDown() override {
    if (!HasFailure()) std::filesystem::remove_all(dir_);
  }
  std::string Path(const std::string& n) const { return absl::StrCat(dir_, "/", n); }
  std::string Url(int port, const char* path) const { return absl::StrCat("http://127.0.0.1:", port, path); }
  std::map<std::string, double> Scrape(int port) {
    testing::HttpResponse r = HttpGet(Url(port, "/metrics"));
    return r.code == 200 ? testing::ParsePrometheus(r.body) : std::map<std::string, double>{};
  }

  std::string dir_;
  int ports_[6];
};

TEST_F(MetricsTest, LearnerAndActorsServeMetricsAndHealth) {
  Process learner({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("run")}, Path("learner.out"));
  std::vector<Process> actors;
  for (int i = 0; i < 2; ++i) {
    actors.emplace_back(std::vector<std::string>{Bin("avdrl-actor"), "--learner", absl::StrCat("tcp://127.0.0.1:", ports_[2]),
                                                 "--envs", "2", "--metrics-bind", absl::StrCat("127.0.0.1:", ports_[4 + i])},
                        Path(absl::StrCat("actor", i, ".out")));
  }
  ASSERT_TRUE(WaitUntil([&] { return Sample(Scrape(ports_[3]), "avdrl_learner_policy_version").value_or(0) >= 4; }, 60s))
      << learner.Log();
  EXPECT_EQ(HttpGet(Url(ports_[3], "/healthz")).code, 200);
  EXPECT_EQ(HttpGet(Url(ports_[3], "/readyz")).code, 200);

  const auto m = Scrape(ports_[3]);
  for (const char* name :
       {"avdrl_learner_env_steps", "avdrl_learner_steps_per_second", "avdrl_learner_policy_version",
        "avdrl_learner_phase{phase=\"ppo\"}", "avdrl_learner_actors_alive", "avdrl_learner_policy_lag{stat=\"mean\"}",
        "avdrl_learner_loss{kind=\"policy\"}", "avdrl_learner_loss{kind=\"value\"}", "avdrl_learner_approx_kl",
        "avdrl_learner_entropy", "avdrl_learner_episode_return{window=\"100\"}", "avdrl_learner_crash_rate{window=\"100\"}",
        "avdrl_learner_rejected_messages_total{reason=\"stale\"}", "avdrl_learner_last_update_timestamp_seconds",
        "avdrl_learner_updates_total", "avdrl_learner_last_checkpoint_version", "avdrl_learner_env_slots_free"}) {
    EXPECT_TRUE(Sample(m, name).has_value()) << name << " missing from the scrape";
  }
  EXPECT_EQ(Sample(m, "avdrl_learner_actors_alive"), 2);
  EXPECT_EQ(Sample(m, "avdrl_learner_phase{phase=\"ppo\"}"), 1);
  EXPECT_EQ(Sample(m, "avdrl_learner_env_slots_free"), 0);
  EXPECT_EQ(Sample(m, "avdrl_learner_curve_enabled"), 0);
  EXPECT_GE(Sample(m, "avdrl_learner_env_steps").value_or(0), 4 * 128);
  EXPECT_GE(Sample(m, "avdrl_learner_last_checkpoint_version").value_or(-1), 3);
  // One env-steps sample per alive actor, as the learner hears it.
  int per_actor = 0;
  for (const auto& [k, v] : m) per_actor += k.rfind("avdrl_learner_actor_env_steps{", 0) == 0;
  EXPECT_EQ(per_actor, 2);

  // Garbage on the trajectory socket shows up as rejected "parse" messages.
  zmq::context_t ctx;
  zmq::socket_t push(ctx, zmq::socket_type::push);
  service::SetLinger(push, 0ms);
  push.connect(absl::StrCat("tcp://127.0.0.1:", ports_[0]));
  zmq::message_t junk("\x08\x96\x01\xff\xff", 5);
  ASSERT_TRUE(push.send(junk, zmq::send_flags::none).has_value());
  EXPECT_TRUE(WaitUntil(
      [&] { return Sample(Scrape(ports_[3]), "avdrl_learner_rejected_messages_total{reason=\"parse\"}").value_or(0) >= 1; },
      20s));
  push.close();

  // The actors' own endpoints.
  std::set<std::string> names;
  for (const auto& [k, v] : Scrape(ports_[3])) names.insert(k.substr(0, k.find('{')));
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(WaitUntil([&] { return Sample(Scrape(ports_[4 + i]), "avdrl_actor_policy_version").value_or(0) >= 1; }, 30s));
    const auto a = Scrape(ports_[4 + i]);
    EXPECT_GT(Sample(a, "avdrl_actor_env_steps_total").value_or(0), 0);
    EXPECT_GT(Sample(a, "avdrl_actor_chunks_sent_total").value_or(0), 0);
    EXPECT_EQ(Sample(a, "avdrl_actor_registrations_total"), 1);
    EXPECT_EQ(Sample(a, "avdrl_actor_reconnects_total"), 0);
    EXPECT_EQ(Sample(a, "avdrl_actor_envs"), 2);
    EXPECT_GE(Sample(a, "avdrl_actor_id").value_or(0), 1);
    EXPECT_TRUE(Sample(a, "avdrl_actor_steps_per_second").has_value());
    EXPECT_EQ(HttpGet(Url(ports_[4 + i], "/readyz")).code, 200);
    EXPECT_EQ(HttpGet(Url(ports_[4 + i], "/healthz")).code, 200);
    for (const auto& [k, v] : a) names.insert(k.substr(0, k.find('{')));
  }

  // Every metric the dashboard and the alert rules use is served (auth only with CURVE on).
  names.insert("avdrl_learner_auth_total");
  for (const char* file : {"deploy/monitoring/avdrl-dashboard.json", "deploy/monitoring/alerts.yml"}) {
    YAML::Node doc = YAML::LoadFile(absl::StrCat(AVDRL_SOURCE_DIR, "/", file));  // JSON is YAML
    std::vector<std::string> exprs;
    CollectExprs(doc, &exprs);
    EXPECT_GE(exprs.size(), 5u) << file;
    for (const std::string& e : exprs) {
      for (const std::string& metric : MetricsIn(e)) {
        EXPECT_TRUE(names.count(metric)) << file << " uses " << metric << ", which nothing serves";
      }
    }
  }

  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(30s), 0) << learner.Log();
  EXPECT_EQ(HttpGet(Url(ports_[3], "/metrics")).code, 0);  // gone with the learner
  for (Process& a : actors) {
    a.Signal(SIGTERM);
    EXPECT_EQ(a.Wait(15s), 0) << a.Log();
  }
}

TEST_F(MetricsTest, ABadMetricsBindIsAStartupError) {
  testing::CommandResult r = testing::RunCommand(
      {Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r"), "--metrics-bind", "learner:9100"}, 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("'learner' is not an IPv4 address"));
  r = testing::RunCommand({Bin("avdrl-actor"), "--learner", "tcp://127.0.0.1:1", "--metrics-bind", "127.0.0.1"}, 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("missing :PORT"));
}

}  // namespace
}  // namespace avdrl
