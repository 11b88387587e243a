// CURVE with real processes: a learner with keys binds beyond loopback without --insecure, serves
// the actor whose key is on its allow-list, and refuses (and logs) clients without a key, with a key
// not on the list or with the wrong server key: they get no config, no weights, no status, and
// their chunks never arrive.
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/service/control_client.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "common/service/curve_keys.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/service/http_client.h"
#include "tests/deploy/deploy_util.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::Bin;
using testing::FreePort;
using testing::Process;
using testing::RunCommand;
using testing::WaitUntil;

class SecureServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("avdrl_secure");
    for (int& p : ports_) p = FreePort();
    std::filesystem::create_directories(Path("allow"));
    for (const char* name : {"learner", "actor", "intruder"}) {
      testing::CommandResult r = RunCommand({Bin("avdrl-keygen"), Path(name)}, 20s);
      ASSERT_EQ(r.code, 0) << r.output;
    }
    std::filesystem::copy_file(Path("actor.pub"), Path("allow/actor.pub"));
    // Every interface: CURVE makes that acceptable without --insecure.
    testing::WriteText(
        Path("c.pbtxt"),
        absl::StrCat("sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
                     "model { architecture: ARCH_MLP }\nppo { num_epochs: 2 }\n"
                     "train { seed: 3 num_envs: 2 steps_per_env: 32 total_env_steps: 100000000 }\n"
                     "learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 "
                     "trajectory_bind: \"tcp://0.0.0.0:", ports_[0], "\" weights_bind: \"tcp://0.0.0.0:", ports_[1],
                     "\" control_bind: \"tcp://0.0.0.0:", ports_[2], "\" control_local_bind: \"tcp://127.0.0.1:",
                     ports_[3], "\" metrics_bind: \"127.0.0.1:", ports_[4], "\" }\n"
                     "actor { request_timeout_s: 1 }\n"));
  }
  void TearDown() override {
    if (!HasFailure()) std::filesystem::remove_all(dir_);
  }
  std::string Path(const std::string& n) const { return absl::StrCat(dir_, "/", n); }
  std::string Endpoint(int i) const { return absl::StrCat("tcp://127.0.0.1:", ports_[i]); }

  Process Learner() {
    return Process({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("run"),
                    "--curve-secret-key", Path("learner.key"), "--curve-allow", Path("allow")},
                   Path("learner.out"));
  }
  Process Actor(const std::string& key, const std::string& server_key, const std::string& log) {
    std::vector<std::string> argv = {Bin("avdrl-actor"), "--learner", Endpoint(2), "--envs", "2",
                                     "--give-up-after-s", "4"};
    if (!key.empty()) {
      argv.insert(argv.end(), {"--curve-secret-key", Path(key), "--curve-server-key", Path(server_key)});
    }
    return Process(argv, Path(log));
  }
  std::map<std::string, double> Scrape() {
    testing::HttpResponse r = testing::HttpGet(absl::StrCat("http://127.0.0.1:", ports_[4], "/metrics"));
    return r.code == 200 ? testing::ParsePrometheus(r.body) : std::map<std::string, double>{};
  }
  double Metric(const std::string& key) { return testing::Sample(Scrape(), key).value_or(-1); }
  std::string Status(const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {Bin("avdrl-learner"), "status", "--timeout-s", "2"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    testing::CommandResult r = RunCommand(argv, 20s);
    return absl::StrCat("exit ", r.code, "\n", r.output);
  }

  std::string dir_;
  int ports_[5];
};

TEST_F(SecureServiceTest, OnlyListedKeysGetConfigWeightsOrStatus) {
  Process learner = Learner();
  ASSERT_TRUE(WaitUntil([&] { return Metric("avdrl_learner_curve_enabled") == 1; }, 30s)) << learner.Log();
  EXPECT_THAT(learner.Log(), Not(HasSubstr("--insecure")));
  EXPECT_THAT(learner.Log(), HasSubstr("1 client key(s) allowed"));

  // The listed actor trains.
  Process good = Actor("actor.key", "learner.pub", "good.log");
  ASSERT_TRUE(WaitUntil([&] { return Metric("avdrl_learner_policy_version") >= 3; }, 60s))
      << learner.Log() << good.Log();
  EXPECT_GE(Metric("avdrl_learner_auth_total{result=\"accepted\"}"), 3);  // control, PUSH, SUB

  // An actor with a key not on the list, one without keys, one with the wrong server key: none
  // registers; each gives up after its bound.
  Process intruder = Actor("intruder.key", "learner.pub", "intruder.log");
  Process plain = Actor("", "", "plain.log");
  Process confused = Actor("actor.key", "intruder.pub", "confused.log");
  EXPECT_EQ(intruder.Wait(30s), 1) << intruder.Log();
  EXPECT_EQ(plain.Wait(30s), 1) << plain.Log();
  EXPECT_EQ(confused.Wait(30s), 1) << confused.Log();
  for (Process* p : {&intruder, &plain, &confused}) {
    EXPECT_THAT(p->Log(), HasSubstr("no learner at"));
    EXPECT_THAT(p->Log(), Not(HasSubstr("registered with")));
  }
  const std::string intruder_key = *service::ReadPublicKeyFile(Path("intruder.pub"));
  EXPECT_THAT(learner.Log(), HasSubstr(absl::StrCat("public key ", intruder_key, " is not on the allow-list")));
  // The keyless client: libzmq reports a mechanism mismatch, or a hang-up when the client saw the
  // mismatch first (a race between the two greetings; curve_server.cc HandleMonitorEvent).
  EXPECT_THAT(learner.Log(), ::testing::AnyOf(HasSubstr("the client does not use CURVE (no key configured)"),
                                              HasSubstr("the client hung up during the handshake")));
  EXPECT_GE(Metric("avdrl_learner_auth_total{result=\"refused_key\"}"), 1);
  EXPECT_GE(Metric("avdrl_learner_auth_total{result=\"failed_handshake\"}"), 2);  // plain + confused
  EXPECT_EQ(Metric("avdrl_learner_actors_alive"), 1);

  // In-process clients: no weights over control, none over PUB, and a chunk pushed with a refused
  // key never reaches the learner (no rejection is even counted).
  zmq::context_t ctx;
  const service::CurveKeyPair intruder_pair = *service::ReadKeyPairFile(Path("intruder.key"));
  const std::string learner_pub = *service::ReadPublicKeyFile(Path("learner.pub"));
  const service::SocketSetup intruder_setup = service::CurveClientSetup(intruder_pair, learner_pub);
  for (const service::SocketSetup& setup : {service::SocketSetup(), intruder_setup}) {
    service::ControlClient client(&ctx, Endpoint(2), setup);
    proto::Envelope req;
    req.mutable_get_weights();
    absl::StatusOr<proto::Envelope> rep = client.Request(req, 1500ms);
    EXPECT_FALSE(rep.ok());
    EXPECT_TRUE(rep.status().code() == absl::StatusCode::kUnavailable ||
                rep.status().code() == absl::StatusCode::kDeadlineExceeded)
        << rep.status();
  }
  zmq::socket_t sub(ctx, zmq::socket_type::sub), push(ctx, zmq::socket_type::push);
  service::SetLinger(sub, 0ms);
  service::SetLinger(push, 0ms);
  intruder_setup(sub);
  intruder_setup(push);
  sub.set(zmq::sockopt::subscribe, "");
  // Counted before the two connect: each is refused at least once. (Whether libzmq reconnects
  // after a refusal depends on whether the client reads the ZAP error before the server closes
  // the connection, so more refusals than one each are not guaranteed.)
  const double refused = Metric("avdrl_learner_auth_total{result=\"refused_key\"}");
  sub.connect(Endpoint(1));
  push.connect(Endpoint(0));
  zmq::message_t junk("\x08\x96\x01\xff\xff", 5);
  (void)push.send(junk, zmq::send_flags::dontwait);  // queued, never delivered
  const double v0 = Metric("avdrl_learner_policy_version");
  // Several versions are published while the SUB and the PUSH are refused.
  ASSERT_TRUE(WaitUntil(
      [&] {
        return Metric("avdrl_learner_policy_version") >= v0 + 3 &&
               Metric("avdrl_learner_auth_total{result=\"refused_key\"}") >= refused + 2;
      },
      60s))
      << learner.Log();
  zmq::message_t msg;
  EXPECT_FALSE(service::TryRecv(sub, &msg)) << "a refused subscriber received " << msg.size() << " bytes";
  EXPECT_EQ(Metric("avdrl_learner_rejected_messages_total{reason=\"parse\"}"), 0);
  sub.close();
  push.close();

  // Status: with the listed key, yes; without or with the intruder's, no; the plain loopback
  // endpoint (control_local_bind) answers without keys.
  EXPECT_THAT(Status({"--connect", Endpoint(2), "--curve-secret-key", Path("actor.key"), "--curve-server-key",
                      Path("learner.pub")}),
              HasSubstr("actors alive: 1"));
  EXPECT_THAT(Status({"--connect", Endpoint(2)}), HasSubstr("exit 1"));
  EXPECT_THAT(Status({"--connect", Endpoint(2), "--curve-secret-key", Path("intruder.key"),
                      "--curve-server-key", Path("learner.pub")}),
              HasSubstr("exit 1"));
  EXPECT_THAT(Status({"--connect", Endpoint(3)}), HasSubstr("actors alive: 1"));

  // The evaluator pulls a checkpoint with the listed key, and gets nothing without one.
  learner.Signal(SIGUSR1);
  ASSERT_TRUE(WaitUntil([&] { return std::filesystem::exists(Path("run/checkpoints/latest.pb")); }, 30s));
  auto pull = [&](const std::vector<std::string>& keys, const std::string& out) {
    std::vector<std::string> argv = {Bin("avdrl-evaluator"), "run", "--checkpoint",
                                     absl::StrCat(Endpoint(2), "@latest"), "--timeout-s", "3",
                                     "--episodes", "1", "--quiet", "--no-trace", "--out", Path(out)};
    argv.insert(argv.end(), keys.begin(), keys.end());
    testing::CommandResult r = RunCommand(argv, 60s);
    return absl::StrCat("exit ", r.code, "\n", r.output);
  };
  EXPECT_THAT(pull({"--curve-secret-key", Path("actor.key"), "--curve-server-key", Path("learner.pub")}, "ev"),
              HasSubstr("exit 0"));
  EXPECT_TRUE(std::filesystem::exists(Path("ev/summary.json")));
  EXPECT_THAT(pull({}, "ev_plain"), HasSubstr("exit 1"));
  EXPECT_THAT(pull({"--curve-secret-key", Path("intruder.key"), "--curve-server-key", Path("learner.pub")},
                   "ev_intruder"),
              HasSubstr("exit 1"));

  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(30s), 0) << learner.Log();
  good.Signal(SIGTERM);
  EXPECT_EQ(good.Wait(15s), 0) << good.Log();
}

TEST_F(SecureServiceTest, KeyFlagsComeInPairsAndBadFilesAreNamed) {
  testing::CommandResult r = RunCommand({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r1"),
                                         "--curve-secret-key", Path("learner.key")},
                                        20s);
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.output, HasSubstr("--curve-allow"));
  r = RunCommand({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r2"), "--curve-secret-key",
                  Path("learner.pub"), "--curve-allow", Path("allow")},
                 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("holds no secret-key line"));
  std::filesystem::create_directories(Path("empty"));
  r = RunCommand({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r3"), "--curve-secret-key",
                  Path("learner.key"), "--curve-allow", Path("empty")},
                 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("holds no public key"));
  r = RunCommand({Bin("avdrl-actor"), "--learner", Endpoint(2), "--curve-secret-key", Path("actor.key")}, 20s);
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.output, HasSubstr("--curve-server-key"));
  // Without keys, every-interface binds still need --insecure.
  r = RunCommand({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r4")}, 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("--insecure"));
  // control_local_bind must stay on loopback.
  r = RunCommand({Bin("avdrl-learner"), "--config", Path("c.pbtxt"), "--run-dir", Path("r5"), "--insecure",
                  "--control-local-bind", "tcp://0.0.0.0:1234"},
                 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("not a loopback address"));
}

// avdrl-keygen creates the key's folder; a folder it cannot create and an existing key are named.
TEST_F(SecureServiceTest, KeygenCreatesTheFolderAndNamesWhatStopsIt) {
  testing::CommandResult r = RunCommand({Bin("avdrl-keygen"), Path("new/keys/a")}, 20s);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(Path("new/keys/a.key")));
  EXPECT_TRUE(std::filesystem::exists(Path("new/keys/a.pub")));
  r = RunCommand({Bin("avdrl-keygen"), Path("new/keys/a")}, 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("a.key"));
  testing::WriteText(Path("plain"), "not a folder\n");
  r = RunCommand({Bin("avdrl-keygen"), Path("plain/b")}, 20s);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.output, HasSubstr("cannot create folder"));
}

}  // namespace
}  // namespace avdrl
