// Three hosts on one machine: network namespaces joined by veth pairs to a bridge that lives in a
// fourth ("switch") namespace, so nothing is added to the machine's own network and no packet can
// leave the namespaces the test made. The learner runs on host 0 and actors on hosts 1 and 2, with
// CURVE on, over their 10.123.0.0/24 addresses. Host 2 is cut off (its switch port down) for
// longer than the heartbeat timeout: the learner counts it dead and trains on with host 1; when the
// port comes back, host 2's actor is re-admitted with its id and env range. Nothing is lost or
// counted twice: every chunk host 1 sent went into exactly one update, host 2's chunks went into
// the updates it was part of, and no chunk was taken twice (no duplicates).
// Skipped, naming the reason, without root or where `ip netns` does not work.
#include <fcntl.h>
#include <sched.h>
#include <unistd.h>

#include <filesystem>
#include <regex>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/rl/checkpoint.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/service/http_client.h"
#include "tests/deploy/deploy_util.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::Bin;
using testing::Process;
using testing::RunCommand;
using testing::Sample;
using testing::WaitUntil;

constexpr int kHosts = 3;
constexpr int kPortBase = 5555;  // each namespace has its own port space
constexpr int kLearnerMetricsPort = 9100;
constexpr int kActorMetricsPort = 9101;

// The namespaces, veths and bridge; removed by the destructor (deleting a namespace deletes the
// interfaces in it).
class NetnsHosts {
 public:
  NetnsHosts() : prefix_(absl::StrCat("avdrl", getpid() % 100000)) {}
  ~NetnsHosts() {
    for (const std::string& ns : created_) RunCommand({ip_, "netns", "delete", ns}, 10s);
  }

  // Empty on success, else why not.
  std::string Create() {
    std::optional<std::string> ip = testing::FindTool("ip");
    if (!ip) return "the `ip` tool (iproute2) is not installed";
    ip_ = *ip;
    for (const std::string& ns : Names()) {
      testing::CommandResult r = RunCommand({ip_, "netns", "add", ns}, 10s);
      if (r.code != 0) return absl::StrCat("`ip netns add` failed: ", r.output);
      created_.push_back(ns);
    }
    const std::string sw = Switch();
    std::vector<std::vector<std::string>> cmds = {{"-n", sw, "link", "add", "br0", "type", "bridge"},
                                                  {"-n", sw, "link", "set", "br0", "up"},
                                                  {"-n", sw, "link", "set", "lo", "up"}};
    for (int i = 0; i < kHosts; ++i) {
      const std::string port = absl::StrCat("p", i);
      cmds.push_back({"-n", Host(i), "link", "add", "eth0", "type", "veth", "peer", "name", port, "netns", sw});
      cmds.push_back({"-n", sw, "link", "set", port, "master", "br0"});
      cmds.push_back({"-n", sw, "link", "set", port, "up"});
      cmds.push_back({"-n", Host(i), "addr", "add", absl::StrCat(Ip(i), "/24"), "dev", "eth0"});
      cmds.push_back({"-n", Host(i), "link", "set", "eth0", "up"});
      cmds.push_back({"-n", Host(i), "link", "set", "lo", "up"});
    }
    for (auto& c : cmds) {
      c.insert(c.begin(), ip_);
      testing::CommandResult r = RunCommand(c, 10s);
      if (r.code != 0) return absl::StrCat("`", absl::StrJoin(c, " "), "` failed: ", r.output);
    }
    return "";
  }

  std::string Host(int i) const { return absl::StrCat(prefix_, "-h", i); }
  std::string Switch() const { return prefix_ + "-sw"; }
  static std::string Ip(int i) { return absl::StrCat("10.123.0.", i + 1); }
  const std::string& ip() const { return ip_; }

  // Host i's switch port down (cut off) or up.
  testing::CommandResult SetPort(int i, bool up) {
    return RunCommand({ip_, "-n", Switch(), "link", "set", absl::StrCat("p", i), up ? "up" : "down"}, 10s);
  }

  // Runs `f` on a thread inside host i's network namespace (sockets it opens live there).
  template <typename F>
  auto InHost(int i, F f) const {
    decltype(f()) result{};
    std::thread t([&] {
      const int fd = open(absl::StrCat("/run/netns/", Host(i)).c_str(), O_RDONLY | O_CLOEXEC);
      if (fd < 0) return;
      const int rc = setns(fd, CLONE_NEWNET);
      close(fd);
      if (rc == 0) result = f();
    });
    t.join();
    return result;
  }

  // argv run inside host i.
  std::vector<std::string> Exec(int i, std::vector<std::string> argv) const {
    argv.insert(argv.begin(), {ip_, "netns", "exec", Host(i)});
    return argv;
  }

 private:
  std::vector<std::string> Names() const {
    std::vector<std::string> n = {Switch()};
    for (int i = 0; i < kHosts; ++i) n.push_back(Host(i));
    return n;
  }

  const std::string prefix_;
  std::string ip_;
  std::vector<std::string> created_;
};

struct ActorTotals {
  int64_t id = -1, env_steps = -1, chunks = -1, registrations = -1;
};

ActorTotals ParseActorLog(const std::string& log) {
  static const std::regex re("actor (\\d+): (\\d+) env steps, (\\d+) chunks sent, (\\d+) registrations");
  std::smatch m;
  ActorTotals t;
  if (std::regex_search(log, m, re)) {
    t.id = std::stoll(m[1]);
    t.env_steps = std::stoll(m[2]);
    t.chunks = std::stoll(m[3]);
    t.registrations = std::stoll(m[4]);
  }
  return t;
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

class NetnsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (geteuid() != 0) GTEST_SKIP() << "network-namespace test skipped: it needs root (ip netns)";
    const std::string why = hosts_.Create();
    if (!why.empty()) GTEST_SKIP() << "network-namespace test skipped: " << why;
    dir_ = testing::MakeTempDir("avdrl_netns");
    std::filesystem::create_directories(Path("allow"));
    for (const char* k : {"learner", "actor1", "actor2"}) {
      testing::CommandResult r = RunCommand({Bin("avdrl-keygen"), Path(k)}, 20s);
      ASSERT_EQ(r.code, 0) << r.output;
    }
    std::filesystem::copy_file(Path("actor1.pub"), Path("allow/actor1.pub"));
    std::filesystem::copy_file(Path("actor2.pub"), Path("allow/actor2.pub"));
  }
  void TearDown() override {
    reaper_.KillAll();
    if (!dir_.empty() && !HasFailure()) std::filesystem::remove_all(dir_);
  }
  std::string Path(const std::string& n) const { return absl::StrCat(dir_, "/", n); }

  std::map<std::string, double> Scrape(int host, int port) {
    const std::string url = absl::StrCat("http://", NetnsHosts::Ip(host), ":", port, "/metrics");
    return hosts_.InHost(host, [&] {
      testing::HttpResponse r = testing::HttpGet(url, 2000);
      return r.code == 200 ? testing::ParsePrometheus(r.body) : std::map<std::string, double>{};
    });
  }
  double Learner(const std::string& key) { return Sample(Scrape(0, kLearnerMetricsPort), key).value_or(-1); }

  // The learner's id for the actor on `host` ("hostN"), or -1.
  int ActorId(const std::string& host) {
    static const std::regex re("avdrl_learner_actor_envs\\{actor=\"(\\d+)\",host=\"([^\"]+)\"\\}");
    for (const auto& [k, v] : Scrape(0, kLearnerMetricsPort)) {
      std::smatch m;
      if (std::regex_match(k, m, re) && m[2] == host) return std::stoi(m[1]);
    }
    return -1;
  }

  testing::ChildReaper reaper_;  // declared first: it ends whatever is left last
  NetnsHosts hosts_;
  std::string dir_;
};

TEST_F(NetnsTest, AnActorHostCutOffIsCountedDeadAndReadmittedWithNothingLostOrDoubleCounted) {
  const std::string learner_ip = NetnsHosts::Ip(0);
  const std::string control = absl::StrCat("tcp://", learner_ip, ":", kPortBase + 2);
  testing::WriteText(
      Path("c.pbtxt"),
      absl::StrCat("sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
                   "model { architecture: ARCH_MLP }\nppo { num_epochs: 2 }\n"
                   "train { seed: 11 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000 }\n"
                   "learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 "
                   "trajectory_bind: \"tcp://", learner_ip, ":", kPortBase, "\" weights_bind: \"tcp://", learner_ip,
                   ":", kPortBase + 1, "\" control_bind: \"", control, "\" metrics_bind: \"", learner_ip, ":",
                   kLearnerMetricsPort, "\" }\n"
                   "actor { request_timeout_s: 1 reconnect_max_s: 1 }\n"));
  Process learner(hosts_.Exec(0, {Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("run"),
                                  "--curve-secret-key", Path("learner.key"), "--curve-allow", Path("allow")}),
                  Path("learner.out"));
  std::vector<Process> actors;
  for (int h = 1; h <= 2; ++h) {
    actors.emplace_back(
        hosts_.Exec(h, {Bin("avdrl-actor"), "--learner", control, "--envs", "2", "--hostname", absl::StrCat("host", h),
                        "--curve-secret-key", Path(absl::StrCat("actor", h, ".key")), "--curve-server-key",
                        Path("learner.pub"), "--metrics-bind", absl::StrCat(NetnsHosts::Ip(h), ":", kActorMetricsPort)}),
        Path(absl::StrCat("actor", h, ".out")));
  }
  ASSERT_TRUE(WaitUntil([&] { return Learner("avdrl_learner_policy_version") >= 3; }, 60s))
      << learner.Log() << actors[0].Log() << actors[1].Log();
  EXPECT_EQ(Learner("avdrl_learner_actors_alive"), 2);
  const int id1 = ActorId("host1"), id2 = ActorId("host2");
  ASSERT_GT(id1, 0);
  ASSERT_GT(id2, 0);
  // The host namespaces really are apart: host 1 cannot reach host 2's metrics once host 2 is cut.

  // Cut host 2 off.
  ASSERT_EQ(hosts_.SetPort(2, false).code, 0);
  ASSERT_TRUE(WaitUntil([&] { return Learner("avdrl_learner_actors_alive") == 1; }, 30s)) << learner.Log();
  EXPECT_EQ(ActorId("host2"), -1);
  EXPECT_TRUE(Scrape(1, kActorMetricsPort).size() > 0);
  EXPECT_TRUE(hosts_.InHost(1, [&] {
    return testing::HttpGet(absl::StrCat("http://", NetnsHosts::Ip(2), ":", kActorMetricsPort, "/metrics"), 500).code == 0;
  }));
  const double v_cut = Learner("avdrl_learner_policy_version");
  ASSERT_TRUE(WaitUntil([&] { return Learner("avdrl_learner_policy_version") >= v_cut + 3; }, 60s))
      << "training did not carry on without host 2\n" << learner.Log();
  EXPECT_EQ(Learner("avdrl_learner_batch_envs"), 2);
  EXPECT_THAT(learner.Log(), HasSubstr(absl::StrCat("actor ", id2, " missed its heartbeats: counted dead")));

  // Restore it: re-admitted with its id, and in the batches again.
  ASSERT_EQ(hosts_.SetPort(2, true).code, 0);
  ASSERT_TRUE(WaitUntil([&] { return ActorId("host2") == id2; }, 60s)) << learner.Log() << actors[1].Log();
  const double v_back = Learner("avdrl_learner_policy_version");
  ASSERT_TRUE(WaitUntil(
      [&] {
        return Learner("avdrl_learner_policy_version") >= v_back + 3 && Learner("avdrl_learner_batch_envs") == 4;
      },
      60s))
      << learner.Log();
  EXPECT_GE(Sample(Scrape(2, kActorMetricsPort), "avdrl_actor_reconnects_total").value_or(0), 1);
  EXPECT_EQ(Sample(Scrape(1, kActorMetricsPort), "avdrl_actor_reconnects_total"), 0);
  EXPECT_EQ(Learner("avdrl_learner_rejected_messages_total{reason=\"duplicate\"}"), 0);
  EXPECT_GE(Learner("avdrl_learner_auth_total{result=\"accepted\"}"), 6);

  const double stale = Learner("avdrl_learner_rejected_messages_total{reason=\"stale\"}");
  const double unknown = Learner("avdrl_learner_rejected_messages_total{reason=\"unknown_actor\"}");
  learner.Signal(SIGTERM);
  ASSERT_EQ(learner.Wait(30s), 0) << learner.Log();
  for (Process& a : actors) {
    a.Signal(SIGTERM);
    EXPECT_EQ(a.Wait(15s), 0) << a.Log();
  }
  const std::string llog = learner.Log();
  EXPECT_EQ(Count(llog, absl::StrCat("actor ", id1, " missed its heartbeats")), 0) << llog;
  EXPECT_EQ(Count(llog, absl::StrCat("actor ", id2, " joined from host2")), 2) << llog;
  const ActorTotals a1 = ParseActorLog(actors[0].Log()), a2 = ParseActorLog(actors[1].Log());
  ASSERT_EQ(a1.id, id1) << actors[0].Log();
  ASSERT_EQ(a2.id, id2) << actors[1].Log();
  EXPECT_EQ(a1.registrations, 1);
  EXPECT_GE(a2.registrations, 2);

  // The accounting, from metrics.csv (one row per update) and the final checkpoint.
  std::istringstream csv(testing::ReadText(Path("run/metrics.csv")));
  std::string line;
  std::getline(csv, line);
  const std::vector<std::string> header = absl::StrSplit(line, ',');
  auto column = [&](const std::string& name) {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const size_t c_envs = column("envs_in_batch"), c_dup = column("dropped_duplicate");
  ASSERT_LT(c_envs, header.size());
  ASSERT_LT(c_dup, header.size());
  int64_t rows = 0, envs_total = 0, rows_without_host2 = 0;
  double duplicates = -1;
  while (std::getline(csv, line)) {
    const std::vector<std::string> cells = absl::StrSplit(line, ',');
    double envs = 0;
    ASSERT_TRUE(absl::SimpleAtod(cells[c_envs], &envs)) << line;
    ASSERT_TRUE(envs == 2 || envs == 4) << line;
    ++rows;
    envs_total += static_cast<int64_t>(envs);
    rows_without_host2 += envs == 2;
    ASSERT_TRUE(absl::SimpleAtod(cells[c_dup], &duplicates));
  }
  EXPECT_EQ(duplicates, 0);
  EXPECT_GE(rows_without_host2, 3);  // trained on while host 2 was away
  constexpr int64_t kStepsPerEnv = 32, kChunkSteps = 16, kEnvsPerActor = 2;
  constexpr int64_t kChunksPerBatch = kStepsPerEnv / kChunkSteps;
  auto ck = rl::ReadCheckpoint(Path("run/checkpoints/latest.pb"));
  ASSERT_TRUE(ck.ok()) << ck.status();
  EXPECT_EQ(ck->counters().env_steps(), envs_total * kStepsPerEnv);
  EXPECT_EQ(ck->counters().policy_version(), rows);
  std::cout << "accounting: " << rows << " updates (" << rows_without_host2 << " without host 2); host 1 sent "
            << a1.chunks << " chunks, host 2 sent " << a2.chunks << " (registered " << a2.registrations
            << " times); rejected while it was away: stale " << stale << ", unknown_actor " << unknown << "\n";
  // Host 1 was in every batch: all it sent was trained on once, except the batch the stop cut short.
  const int64_t host1_trained = rows * kEnvsPerActor * kStepsPerEnv;
  const int64_t host1_sent = a1.chunks * kChunkSteps * kEnvsPerActor;
  EXPECT_GE(host1_sent, host1_trained);
  EXPECT_LE(host1_sent, host1_trained + kChunksPerBatch * kChunkSteps * kEnvsPerActor);
  // Host 2 was in the batches with 4 env copies; what it sent while cut off was dropped, not used.
  const int64_t host2_trained = (rows - rows_without_host2) * kEnvsPerActor * kStepsPerEnv;
  EXPECT_GE(a2.chunks * kChunkSteps * kEnvsPerActor, host2_trained);
  EXPECT_GT(host2_trained, 0);
}

}  // namespace
}  // namespace avdrl
