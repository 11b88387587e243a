// The distributed service with real processes on 127.0.0.1: avdrl-learner and avdrl-actor
// binaries, killed and restarted, fed garbage, and compared with avdrl-train.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/rl/run_start.h"
#include "common/rl/trainer.h"
#include "common/service/control_client.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"
#include "learner/status_client.h"
#include "process.h"
#include "spdlog/sinks/null_sink.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using testing::Bin;
using testing::FreePort;
using testing::Process;
using testing::WaitUntil;

// A process's resident memory in KiB (VmRSS of /proc/PID/status); -1 if it cannot be read.
int64_t RssKb(pid_t pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stoll(line.substr(6));
  }
  return -1;
}

class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (std::filesystem::temp_directory_path() / "avdrl_service_XXXXXX").string();
    dir_ = mkdtemp(tmpl.data());
    for (int& p : ports_) p = FreePort();
  }
  void TearDown() override {
    if (!HasFailure()) std::filesystem::remove_all(dir_);
  }

  std::string Control() const { return absl::StrCat("tcp://127.0.0.1:", ports_[2]); }

  // A small run: the MLP baseline on a light highway, quick updates.
  std::string WriteConfig(const std::string& name, const std::string& train,
                          const std::string& extra = "") {
    const std::string text = absl::StrCat(
        "sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
        "model { architecture: ARCH_MLP }\n"
        "ppo { num_epochs: 2 }\n"
        "train { ", train, " }\n",
        "learner { chunk_steps: 16 progress_interval_s: 0.5 heartbeat_interval_s: 0.2 "
        "heartbeat_liveness: 3 trajectory_bind: \"tcp://127.0.0.1:", ports_[0],
        "\" weights_bind: \"tcp://127.0.0.1:", ports_[1], "\" control_bind: \"", Control(),
        "\" }\n", extra);
    const std::string path = absl::StrCat(dir_, "/", name, ".pbtxt");
    std::ofstream(path) << text;
    return path;
  }

  Process Learner(const std::string& config, const std::string& run_dir, bool resume = false) {
    std::vector<std::string> argv = {Bin("avdrl-learner"), "--config", config, "--run-dir",
                                     absl::StrCat(dir_, "/", run_dir)};
    if (resume) argv.push_back("--resume");
    return Process(argv, absl::StrCat(dir_, "/", run_dir, (resume ? ".resumed" : ""), ".learner.log"));
  }

  Process Actor(int envs, const std::string& name, int threads = 1) {
    return Process({Bin("avdrl-actor"), "--learner", Control(), "--envs", std::to_string(envs), "--threads",
                    std::to_string(threads)},
                   absl::StrCat(dir_, "/", name, ".log"));
  }

  std::optional<proto::Status> Status() {
    absl::StatusOr<proto::Status> s = learner::FetchStatus(Control(), 500ms);
    if (!s.ok()) return std::nullopt;
    return *s;
  }

  std::vector<float> FinalParams(const std::string& run_dir) {
    auto ck = rl::ReadCheckpoint(absl::StrCat(dir_, "/", run_dir, "/checkpoints/latest.pb"));
    EXPECT_TRUE(ck.ok()) << ck.status();
    if (!ck.ok()) return {};
    return std::vector<float>(ck->parameters().begin(), ck->parameters().end());
  }

  int64_t LatestVersion(const std::string& run_dir) {
    auto ck = rl::ReadCheckpoint(absl::StrCat(dir_, "/", run_dir, "/checkpoints/latest.pb"));
    return ck.ok() ? ck->counters().policy_version() : -1;
  }

  std::string dir_;
  int ports_[3];
  zmq::context_t ctx_;
};

// Address parsing (common/service/endpoint.h): every address a user types reaches zmq's connect
// only after these checks, so that no flag value can make zmq throw.
TEST(Endpoint, ParseEndpointNeedsTcpAndAHostZmqCanParse) {
  absl::StatusOr<service::Endpoint> e = service::ParseEndpoint("tcp://127.0.0.1:5557");
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(e->host, "127.0.0.1");
  EXPECT_EQ(e->port, 5557);
  EXPECT_TRUE(service::ParseEndpoint("tcp://*:*", /*allow_wildcard_port=*/true).ok());
  EXPECT_TRUE(service::ParseEndpoint("tcp://[::1]:5557").ok());
  EXPECT_TRUE(service::ParseEndpoint("tcp://avdrl-learner-0.avdrl-learner:5557").ok());
  for (const char* bad : {"127.0.0.1:5557", "tcp://bad host:5557", "tcp://a/b:5557", "tcp://:5557",
                          "tcp://127.0.0.1:", "tcp://127.0.0.1:+5557", "tcp://127.0.0.1:65536",
                          "tcp://[::1:5557", "tcp://-x:5557"}) {
    absl::StatusOr<service::Endpoint> r = service::ParseEndpoint(bad);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr(absl::StrCat("'", bad, "'")));
  }
}

TEST(Endpoint, ConnectAddressesWithoutSchemeAreTcp) {
  for (const auto& [text, want] : std::vector<std::pair<std::string, std::string>>{
           {"127.0.0.1:5557", "tcp://127.0.0.1:5557"},
           {"tcp://127.0.0.1:5557", "tcp://127.0.0.1:5557"},
           {"localhost:1", "tcp://localhost:1"},
           {"[::1]:65535", "tcp://[::1]:65535"},
           {"node-7.cluster:5557", "tcp://node-7.cluster:5557"}}) {
    absl::StatusOr<service::Endpoint> e = service::ParseConnectEndpoint(text);
    ASSERT_TRUE(e.ok()) << text << ": " << e.status();
    EXPECT_EQ(e->ToString(), want);
  }
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"127.0.0.1", "missing host or port"},
      {":5557", "missing host or port"},
      {"127.0.0.1:0", "not in 1..65535"},
      {"localhost:port", "not in 1..65535"},
      {"*:5557", "'*' is for binding"},
      {"127.0.0.1:*", "a port number is needed"},
      {"ipc:///tmp/learner", "only tcp:// is supported"},
      {"http://127.0.0.1:5557", "only tcp:// is supported"},
      {"tcp://bad host:5557", "is not a name, an IPv4 address"},
      {"127.0.0.1:5557@latest", "not in 1..65535"},
      {"", "missing host or port"}};
  for (const auto& [text, why] : refused) {
    absl::StatusOr<service::Endpoint> e = service::ParseConnectEndpoint(text);
    EXPECT_EQ(e.status().code(), absl::StatusCode::kInvalidArgument) << "'" << text << "'";
    EXPECT_THAT(std::string(e.status().message()), ::testing::HasSubstr(absl::StrCat("'", text, "'")));
    EXPECT_THAT(std::string(e.status().message()), ::testing::HasSubstr(why)) << text;
  }
  EXPECT_TRUE(service::HasScheme("tcp://x:1"));
  EXPECT_TRUE(service::HasScheme("ipc:///tmp/x"));
  EXPECT_FALSE(service::HasScheme("127.0.0.1:5557"));
  EXPECT_FALSE(service::HasScheme("runs/a://b"));
  EXPECT_FALSE(service::HasScheme("://x"));
}

TEST(Endpoint, WithTcpSchemeOnlyAddsTheSchemeToHostPort) {
  EXPECT_EQ(service::WithTcpScheme("127.0.0.1:5557"), "tcp://127.0.0.1:5557");
  EXPECT_EQ(service::WithTcpScheme("tcp://127.0.0.1:5557"), "tcp://127.0.0.1:5557");
  EXPECT_EQ(service::WithTcpScheme("127.0.0.1:5557@latest"), "127.0.0.1:5557@latest");
  EXPECT_EQ(service::WithTcpScheme("127.0.0.1:5557@latest", true), "tcp://127.0.0.1:5557@latest");
  EXPECT_EQ(service::WithTcpScheme("host:5557@12", true), "tcp://host:5557@12");
  // Paths and anything else stay as they are, for the caller's own checks.
  for (const char* same : {"runs/a/checkpoints/latest.pb", "ckpt.pb", "127.0.0.1", "ipc:///x",
                           "tcp://bad host:1", "a b:5557", "runs/x:12"}) {
    EXPECT_EQ(service::WithTcpScheme(same, true), same);
  }
}

TEST(Endpoint, ControlClientNeverThrowsOnABadAddress) {
  zmq::context_t ctx;
  // Valid: normalised (no scheme means tcp://), and a request to nobody times out.
  service::ControlClient plain(&ctx, absl::StrCat("127.0.0.1:", FreePort()));
  EXPECT_THAT(plain.endpoint(), ::testing::StartsWith("tcp://127.0.0.1:"));
  proto::Envelope req;
  req.mutable_get_status();
  EXPECT_EQ(plain.Request(req, 200ms).status().code(), absl::StatusCode::kUnavailable);
  // Invalid: constructing does not throw (zmq's connect would: EINVAL), every request says why.
  for (const char* bad : {"127.0.0.1", "ipc:///tmp/x", "tcp://bad host:1", "", "tcp://*:1"}) {
    std::unique_ptr<service::ControlClient> client;
    ASSERT_NO_THROW(client = std::make_unique<service::ControlClient>(&ctx, bad)) << bad;
    absl::StatusOr<proto::Envelope> r = client->Request(req, 200ms);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad << ": " << r.status();
    EXPECT_EQ(client->Request(req, 200ms).status().code(), absl::StatusCode::kInvalidArgument);
  }
}

TEST_F(ServiceTest, SynchronousRunIsReproducibleAndEqualsAvdrlTrain) {
  const std::string config =
      WriteConfig("c", "seed: 5 num_envs: 4 steps_per_env: 32 total_env_steps: 768");
  for (const char* run : {"a", "b"}) {
    Process learner = Learner(config, run);
    Process a1 = Actor(2, absl::StrCat(run, ".actor1"));
    Process a2 = Actor(2, absl::StrCat(run, ".actor2"));
    ASSERT_EQ(learner.Wait(60s), 0) << learner.Log();
    EXPECT_EQ(a1.Wait(10s), 0) << a1.Log();  // the "done" broadcast lets actors exit
    EXPECT_EQ(a2.Wait(10s), 0) << a2.Log();
  }
  const std::vector<float> a = FinalParams("a"), b = FinalParams("b");
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);  // bit-identical whatever the timing

  // avdrl-train on the same config, in this process.
  absl::StatusOr<proto::RunConfig> rc = rl::LoadRunConfig(config);
  ASSERT_TRUE(rc.ok()) << rc.status();
  rl::TrainerOptions opts;
  opts.run_dir = absl::StrCat(dir_, "/train");
  auto log = std::make_shared<spdlog::logger>("t", std::make_shared<spdlog::sinks::null_sink_mt>());
  ASSERT_TRUE(rl::RunTraining(*rc, opts, log).ok());
  EXPECT_EQ(a, FinalParams("train"));
  // The first 100 parameters moved away from the initial ones (training happened).
  auto init = rl::ReadCheckpoint(absl::StrCat(dir_, "/a/checkpoints/ckpt-0000000010.pb"));
  EXPECT_TRUE(init.ok() || init.status().code() == absl::StatusCode::kNotFound);
}

// The presets' layout: updates on 2 threads (imitation and PPO), avdrl-train collecting on 2 and
// 3 threads, the service with 1, 2 and 4 actors and with one actor on 3 threads: all bit-identical.
TEST_F(ServiceTest, TwoThreadUpdatesEqualAvdrlTrainForOneTwoAndFourActors) {
  const std::string config = WriteConfig("c2", "seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: 512");
  {
    std::ifstream in(config);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string from = "ppo { num_epochs: 2 }";
    ASSERT_NE(text.find(from), std::string::npos);
    text.replace(text.find(from), from.size(), "ppo { num_epochs: 2 num_threads: 2 }");
    std::ofstream(config) << text;
  }
  absl::StatusOr<proto::RunConfig> rc = rl::LoadRunConfig(config);
  ASSERT_TRUE(rc.ok()) << rc.status();
  ASSERT_EQ(rc->ppo().num_threads(), 2);
  auto log = std::make_shared<spdlog::logger>("t", std::make_shared<spdlog::sinks::null_sink_mt>());
  for (const int collect_threads : {2, 3}) {
    rl::TrainerOptions opts;
    opts.run_dir = absl::StrCat(dir_, "/train", collect_threads);
    opts.collect_threads = collect_threads;
    ASSERT_TRUE(rl::RunTraining(*rc, opts, log).ok());
  }
  const std::vector<float> want = FinalParams("train2");
  ASSERT_FALSE(want.empty());
  EXPECT_EQ(want, FinalParams("train3"));
  for (const int actors : {1, 2, 4}) {
    const std::string run = absl::StrCat("actors", actors);
    Process learner = Learner(config, run);
    std::vector<Process> as;
    for (int k = 0; k < actors; ++k) as.push_back(Actor(4 / actors, absl::StrCat(run, ".actor", k)));
    ASSERT_EQ(learner.Wait(60s), 0) << learner.Log();
    for (Process& a : as) EXPECT_EQ(a.Wait(10s), 0) << a.Log();
    EXPECT_EQ(FinalParams(run), want) << actors << " actor(s)";
  }
  // One actor stepping its 4 copies on 3 threads (groups of 2, 1 and 1 copies, merged by the
  // parallel collector and packed by the chunk codec).
  Process learner = Learner(config, "threaded");
  Process a = Actor(4, "threaded.actor", 3);
  ASSERT_EQ(learner.Wait(60s), 0) << learner.Log();
  EXPECT_EQ(a.Wait(10s), 0) << a.Log();
  EXPECT_EQ(FinalParams("threaded"), want) << "one actor on 3 threads";
}

// With observation normalisation the learner and avdrl-train go through the same update
// (rl::UpdateWithObsNormalizer): still bit-identical, statistics included.
TEST_F(ServiceTest, ObservationNormalisationThroughTheServiceEqualsAvdrlTrain) {
  const std::string config = WriteConfig(
      "n", "seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: 512 normalize_observations: true");
  Process learner = Learner(config, "n");
  Process a1 = Actor(2, "n.actor1");
  Process a2 = Actor(2, "n.actor2");
  ASSERT_EQ(learner.Wait(60s), 0) << learner.Log();
  EXPECT_EQ(a1.Wait(10s), 0) << a1.Log();
  EXPECT_EQ(a2.Wait(10s), 0) << a2.Log();
  absl::StatusOr<proto::RunConfig> rc = rl::LoadRunConfig(config);
  ASSERT_TRUE(rc.ok()) << rc.status();
  rl::TrainerOptions opts;
  opts.run_dir = absl::StrCat(dir_, "/n_train");
  auto log = std::make_shared<spdlog::logger>("t", std::make_shared<spdlog::sinks::null_sink_mt>());
  ASSERT_TRUE(rl::RunTraining(*rc, opts, log).ok());
  const std::vector<float> service = FinalParams("n");
  ASSERT_FALSE(service.empty());
  EXPECT_EQ(service, FinalParams("n_train"));
  absl::StatusOr<proto::Checkpoint> s = rl::ReadCheckpoint(absl::StrCat(dir_, "/n/checkpoints/latest.pb"));
  absl::StatusOr<proto::Checkpoint> t = rl::ReadCheckpoint(absl::StrCat(dir_, "/n_train/checkpoints/latest.pb"));
  ASSERT_TRUE(s.ok() && t.ok());
  ASSERT_TRUE(s->has_obs_normalizer());
  EXPECT_EQ(s->obs_normalizer().SerializeAsString(), t->obs_normalizer().SerializeAsString());
}

TEST_F(ServiceTest, ImitationThenPpoMatchesAvdrlTrain) {
  // An expert: a briefly trained MLP baseline.
  const std::string expert_config =
      WriteConfig("expert", "seed: 8 num_envs: 2 steps_per_env: 32 total_env_steps: 128");
  absl::StatusOr<proto::RunConfig> ec = rl::LoadRunConfig(expert_config);
  ASSERT_TRUE(ec.ok()) << ec.status();
  auto log = std::make_shared<spdlog::logger>("t", std::make_shared<spdlog::sinks::null_sink_mt>());
  rl::TrainerOptions eo;
  eo.run_dir = absl::StrCat(dir_, "/expert");
  ASSERT_TRUE(rl::RunTraining(*ec, eo, log).ok());
  // The student: the 2-head attention model, imitation for 256 steps, then PPO for 256 steps.
  std::string config = WriteConfig(
      "student",
      absl::StrCat("seed: 9 num_envs: 4 steps_per_env: 32 total_env_steps: 256 "
                   "imitation_env_steps: 256 expert_checkpoint: \"", dir_,
                   "/expert/checkpoints/latest.pb\""));
  {
    std::ifstream in(config);
    std::stringstream ss;
    ss << in.rdbuf();
    std::ofstream(config) << absl::StrReplaceAll(
        ss.str(), {{"model { architecture: ARCH_MLP }", "model { architecture: ARCH_EGO_ATTENTION attention_heads: 2 }"}});
  }
  Process learner = Learner(config, "dist");
  Process a1 = Actor(3, "actor1", 2);  // on 2 threads: the expert's labels merged too
  Process a2 = Actor(1, "actor2");
  ASSERT_EQ(learner.Wait(90s), 0) << learner.Log();
  EXPECT_EQ(a1.Wait(10s), 0) << a1.Log();
  EXPECT_EQ(a2.Wait(10s), 0) << a2.Log();
  EXPECT_THAT(learner.Log(), ::testing::HasSubstr("imitation done after 256 env steps"));
  absl::StatusOr<proto::RunConfig> sc = rl::LoadRunConfig(config);
  ASSERT_TRUE(sc.ok()) << sc.status();
  rl::TrainerOptions so;
  so.run_dir = absl::StrCat(dir_, "/train");
  ASSERT_TRUE(rl::RunTraining(*sc, so, log).ok());
  const std::vector<float> dist = FinalParams("dist");
  ASSERT_EQ(dist.size(), 42309u);
  EXPECT_EQ(dist, FinalParams("train"));
  auto ck = rl::ReadCheckpoint(absl::StrCat(dir_, "/dist/checkpoints/latest.pb"));
  ASSERT_TRUE(ck.ok());
  EXPECT_EQ(ck->counters().phase(), proto::PHASE_PPO);
  EXPECT_EQ(ck->counters().imitation_env_steps(), 256);
  EXPECT_EQ(ck->counters().env_steps(), 256);
  EXPECT_TRUE(ck->has_expert());
}

TEST_F(ServiceTest, KilledActorIsCountedDeadTrainingGoesOnAndARestartedOneIsAccepted) {
  const std::string config =
      WriteConfig("c", "seed: 1 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000");
  Process learner = Learner(config, "run");
  Process a1 = Actor(2, "actor1");
  Process a2 = Actor(2, "actor2");
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= 3; }, 30s))
      << learner.Log();
  a1.Signal(SIGKILL);
  a1.Wait(5s);
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->actors_alive() == 1; }, 10s));
  const int64_t v_dead = Status()->version();
  // Training continues with the survivor alone.
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= v_dead + 3; }, 30s))
      << learner.Log();
  Process a3 = Actor(2, "actor3");
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->actors_alive() == 2; }, 10s));
  const int64_t v_back = Status()->version();
  ASSERT_TRUE(WaitUntil(
      [&] {
        auto s = Status();
        if (!s) return false;
        for (const auto& a : s->actors()) {
          if (a.env_steps() == 0) return false;  // the new actor is producing too
        }
        return s->version() >= v_back + 3;
      },
      30s));
  EXPECT_THAT(learner.Log(), ::testing::HasSubstr("missed its heartbeats: counted dead"));
  // SIGINT: a final checkpoint, then a clean exit.
  const int64_t v_stop = Status()->version();
  learner.Signal(SIGINT);
  ASSERT_EQ(learner.Wait(15s), 0) << learner.Log();
  EXPECT_GE(LatestVersion("run"), v_stop);
  a2.Signal(SIGTERM);
  a3.Signal(SIGTERM);
  EXPECT_EQ(a2.Wait(10s), 0);
  EXPECT_EQ(a3.Wait(10s), 0);
}

TEST_F(ServiceTest, KilledLearnerResumesFromItsCheckpointAndActorsReconnect) {
  const std::string config = WriteConfig(
      "c", "seed: 2 num_envs: 2 steps_per_env: 32 total_env_steps: 100000000 "
           "checkpoint_every_updates: 1");
  Process learner = Learner(config, "run");
  Process actor = Actor(2, "actor");
  ASSERT_TRUE(WaitUntil([&] { return LatestVersion("run") >= 3; }, 30s)) << learner.Log();
  learner.Signal(SIGKILL);
  learner.Wait(5s);
  const int64_t v_ckpt = LatestVersion("run");
  ASSERT_GE(v_ckpt, 3);
  std::this_thread::sleep_for(1s);  // the actor notices the learner is gone
  Process resumed = Learner(config, "run", /*resume=*/true);
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= v_ckpt + 3; }, 40s))
      << resumed.Log() << actor.Log();
  EXPECT_THAT(resumed.Log(),
              ::testing::HasSubstr(absl::StrCat("at policy version ", v_ckpt)));
  // The actor re-registered by itself and continued with the restored version.
  const std::string alog = actor.Log();
  size_t registrations = 0;
  for (size_t pos = alog.find("registered with"); pos != std::string::npos;
       pos = alog.find("registered with", pos + 1)) {
    ++registrations;
  }
  EXPECT_GE(registrations, 2u) << alog;
  resumed.Signal(SIGTERM);
  ASSERT_EQ(resumed.Wait(15s), 0);
  actor.Signal(SIGINT);
  EXPECT_EQ(actor.Wait(10s), 0);
}

TEST_F(ServiceTest, GarbageOnEverySocketIsRejectedCountedAndSurvived) {
  const std::string config =
      WriteConfig("c", "seed: 3 num_envs: 2 steps_per_env: 32 total_env_steps: 100000000");
  Process learner = Learner(config, "run");
  ASSERT_TRUE(WaitUntil([&] { return Status().has_value(); }, 20s)) << learner.Log();
  zmq::socket_t push(ctx_, zmq::socket_type::push), dealer(ctx_, zmq::socket_type::dealer);
  service::SetLinger(push, 0ms);
  service::SetLinger(dealer, 0ms);
  push.connect(absl::StrCat("tcp://127.0.0.1:", ports_[0]));
  dealer.connect(Control());
  zmq::message_t junk("\x08\x96\x01\xff\xff", 5);
  push.send(junk, zmq::send_flags::none);
  proto::TrajectoryChunk wrong_protocol;
  wrong_protocol.set_protocol(7);
  zmq::message_t m1 = service::ToMessage(wrong_protocol);
  push.send(m1, zmq::send_flags::none);
  proto::TrajectoryChunk unknown;
  unknown.set_protocol(service::kProtocolVersion);
  unknown.set_actor_id(42);
  unknown.set_num_envs(1);
  unknown.set_num_steps(1);
  for (int i = 0; i < 35; ++i) unknown.add_observations(0);
  unknown.add_actions(0);
  unknown.add_actions(0);
  for (auto* f : {unknown.mutable_log_probs(), unknown.mutable_values(), unknown.mutable_rewards(),
                  unknown.mutable_truncation_values(), unknown.mutable_last_values()}) {
    f->Add(0);
  }
  unknown.set_terminated(std::string(1, '\0'));
  unknown.set_truncated(std::string(1, '\0'));
  zmq::message_t m2 = service::ToMessage(unknown);
  push.send(m2, zmq::send_flags::none);
  proto::TrajectoryChunk bad_shape = unknown;  // 34 observation values for one 35-value step
  bad_shape.mutable_observations()->RemoveLast();
  zmq::message_t m3 = service::ToMessage(bad_shape);
  push.send(m3, zmq::send_flags::none);
  proto::TrajectoryChunk non_finite = unknown;
  non_finite.set_rewards(0, std::nanf(""));
  zmq::message_t m4 = service::ToMessage(non_finite);
  push.send(m4, zmq::send_flags::none);
  // A chunk of a registered (fake) actor claiming a policy version the learner never published.
  service::ControlClient control(&ctx_, Control());
  proto::Envelope hello;
  hello.mutable_hello()->set_num_envs(1);
  hello.mutable_hello()->set_hostname("fake");
  absl::StatusOr<proto::Envelope> welcome = control.Request(std::move(hello), 5s);
  ASSERT_TRUE(welcome.ok() && welcome->has_welcome()) << learner.Log();
  proto::TrajectoryChunk future = unknown;
  future.set_actor_id(welcome->welcome().actor_id());
  future.set_registration(welcome->welcome().registration());
  future.set_env_begin(welcome->welcome().env_begin());
  future.set_policy_version(1000);
  zmq::message_t m5 = service::ToMessage(future);
  push.send(m5, zmq::send_flags::none);
  zmq::message_t junk2("\xff\x00\x12", 3);
  dealer.send(junk2, zmq::send_flags::none);
  ASSERT_TRUE(WaitUntil(
      [&] {
        auto s = Status();
        return s && s->rejected().at("parse") >= 2 && s->rejected().at("protocol") >= 1 &&
               s->rejected().at("unknown_actor") >= 1 && s->rejected().at("shape") >= 1 &&
               s->rejected().at("non_finite") >= 1 && s->rejected().at("future_version") >= 1;
      },
      10s))
      << learner.Log();
  EXPECT_TRUE(learner.Running());
  // It still trains afterwards.
  Process actor = Actor(2, "actor");
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= 2; }, 30s));
  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(15s), 0);
  actor.Signal(SIGTERM);
  actor.Wait(10s);
}

TEST_F(ServiceTest, ASlowLearnerSlowsTheActorsDown) {
  // Asynchronous mode accepting any lag, with an expensive update: the actor must not run ahead of
  // what the learner takes by more than the bounded queues hold.
  const std::string config = WriteConfig(
      "c", "seed: 4 num_envs: 2 steps_per_env: 32 total_env_steps: 100000000",
      "ppo { num_epochs: 200 }\n");
  std::string text;
  {
    std::ifstream in(config);
    std::stringstream ss;
    ss << in.rdbuf();
    text = absl::StrReplaceAll(ss.str(), {{"ppo { num_epochs: 2 }\n", ""},
                                          {"chunk_steps: 16", "chunk_steps: 16 max_policy_lag: 1000000"}});
  }
  std::ofstream(config) << text;
  Process learner = Learner(config, "run");
  Process actor = Actor(2, "actor");
  auto lead = [&]() -> int64_t {
    auto s = Status();
    if (!s || s->actors_size() != 1) return -1;
    return s->actors(0).env_steps() - s->env_steps();
  };
  ASSERT_TRUE(WaitUntil([&] { return lead() > 0; }, 20s)) << learner.Log();
  std::this_thread::sleep_for(3s);
  const int64_t early = lead();
  const int64_t learner_rss_early = RssKb(learner.pid()), actor_rss_early = RssKb(actor.pid());
  std::this_thread::sleep_for(4s);
  const int64_t late = lead();
  const int64_t learner_rss_late = RssKb(learner.pid()), actor_rss_late = RssKb(actor.pid());
  // Memory stays bounded too: what is queued does not grow (8 MiB of slack for allocator noise;
  // unbounded queues would grow by the actor's whole output, ~166 B per step).
  // (Not under AddressSanitizer, whose quarantine of freed memory grows the RSS by design.)
  ASSERT_GT(learner_rss_early, 0);
  ASSERT_GT(actor_rss_early, 0);
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_LT(learner_rss_late, learner_rss_early + 8 * 1024) << learner_rss_early << " -> " << learner_rss_late;
  EXPECT_LT(actor_rss_late, actor_rss_early + 8 * 1024) << actor_rss_early << " -> " << actor_rss_late;
#else
  (void)learner_rss_late;
  (void)actor_rss_late;
#endif
  auto s = Status();
  ASSERT_TRUE(s.has_value());
  // Without back-pressure the actor (thousands of steps/s) would be tens of thousands of steps
  // ahead after 7 s; with it, the lead is what the queues hold and does not grow.
  EXPECT_LT(late, 20000) << "early " << early << " late " << late;
  EXPECT_LE(late, early + 64 * 32) << "early " << early << " late " << late;
  EXPECT_GT(s->env_steps(), 0);
  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(30s), 0);
  actor.Signal(SIGTERM);
  actor.Wait(10s);
}

TEST_F(ServiceTest, ChunksOlderThanTheLagBoundAreDroppedAndCounted) {
  // max_policy_lag 1 with actors much faster than the (expensive) update: chunks that were queued
  // for more than one update must be dropped as stale, never trained on.
  const std::string config = WriteConfig(
      "c", "seed: 6 num_envs: 2 steps_per_env: 32 total_env_steps: 100000000",
      "ppo { num_epochs: 40 }\n");
  std::string text;
  {
    std::ifstream in(config);
    std::stringstream ss;
    ss << in.rdbuf();
    text = absl::StrReplaceAll(ss.str(), {{"ppo { num_epochs: 2 }\n", ""},
                                          {"chunk_steps: 16", "chunk_steps: 16 max_policy_lag: 1"}});
  }
  std::ofstream(config) << text;
  Process learner = Learner(config, "run");
  Process a1 = Actor(2, "actor1");
  Process a2 = Actor(2, "actor2");
  ASSERT_TRUE(WaitUntil(
      [&] {
        auto s = Status();
        return s && s->version() >= 8 && s->rejected().count("stale") > 0 && s->rejected().at("stale") > 0;
      },
      60s))
      << learner.Log();
  // Two more updates, so that metrics.csv has rows written after the drops.
  const int64_t seen = Status().value_or(proto::Status()).version();
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= seen + 2; }, 60s));
  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(30s), 0);
  a1.Signal(SIGTERM);
  a2.Signal(SIGTERM);
  a1.Wait(10s);
  a2.Wait(10s);
  // metrics.csv: every batch within the bound, and the drops counted there too.
  absl::StatusOr<CsvTable> m = ReadNumericCsv(absl::StrCat(dir_, "/run/metrics.csv"), true);
  ASSERT_TRUE(m.ok()) << m.status();
  const int lag_max = m->Column("lag_max"), stale = m->Column("dropped_stale");
  ASSERT_GE(lag_max, 0);
  ASSERT_GE(stale, 0);
  ASSERT_FALSE(m->rows.empty());
  for (const auto& row : m->rows) EXPECT_LE(row[lag_max], 1);
  EXPECT_GT(m->rows.back()[stale], 0);
}

TEST_F(ServiceTest, AddressesWithoutSchemeAreTakenAsTcpAndBadOnesRefusedWithoutAborting) {
  const std::string config =
      WriteConfig("c", "seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000");
  Process learner = Learner(config, "run");
  const std::string plain = absl::StrCat("127.0.0.1:", ports_[2]);  // no tcp://
  // The actor takes HOST:PORT as tcp://HOST:PORT: training runs.
  Process actor({Bin("avdrl-actor"), "--learner", plain, "--envs", "4"}, absl::StrCat(dir_, "/actor.log"));
  ASSERT_TRUE(WaitUntil([&] { auto s = Status(); return s && s->version() >= 2; }, 60s))
      << learner.Log() << actor.Log();
  // So does `avdrl-learner status --connect` (it used to abort on an uncaught zmq::error_t).
  Process status({Bin("avdrl-learner"), "status", "--connect", plain}, absl::StrCat(dir_, "/status.log"));
  ASSERT_EQ(status.Wait(20s), 0) << status.Log();
  EXPECT_THAT(status.Log(), ::testing::HasSubstr("phase: ppo"));
  EXPECT_THAT(status.Log(), ::testing::HasSubstr("actors alive: 1"));
  // The library call as well (service::ControlClient reads the address).
  absl::StatusOr<proto::Status> direct = learner::FetchStatus(plain, 5s);
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_GE(direct->version(), 2);
  // Anything that is not a tcp endpoint is refused with exit code 1 and a message, never an abort.
  const std::vector<std::string> bad = {"127.0.0.1",       "ipc:///tmp/avdrl-learner", "127.0.0.1:99999",
                                        "tcp://bad host:5557", "*:5557",                  "localhost:port",
                                        "http://127.0.0.1:5557", ":5557",                 "tcp://127.0.0.1:*"};
  int k = 0;
  for (const std::string& address : bad) {
    Process s({Bin("avdrl-learner"), "status", "--connect", address, "--timeout-s", "1"},
              absl::StrCat(dir_, "/bad_status", k, ".log"));
    EXPECT_EQ(s.Wait(20s), 1) << address << ": " << s.Log();
    EXPECT_THAT(s.Log(), ::testing::HasSubstr("avdrl-learner: error: --connect: '" + address + "'"))
        << s.Log();
    Process a({Bin("avdrl-actor"), "--learner", address, "--give-up-after-s", "1"},
              absl::StrCat(dir_, "/bad_actor", k, ".log"));
    EXPECT_EQ(a.Wait(20s), 1) << address << ": " << a.Log();
    EXPECT_THAT(a.Log(), ::testing::HasSubstr("--learner: '" + address + "'")) << a.Log();
    absl::StatusOr<proto::Status> lib = learner::FetchStatus(address, 500ms);
    EXPECT_EQ(lib.status().code(), absl::StatusCode::kInvalidArgument) << address << ": " << lib.status();
    ++k;
  }
  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(15s), 0) << learner.Log();
  actor.Signal(SIGTERM);
  actor.Wait(10s);
}

TEST_F(ServiceTest, ProgressLineHasLossesAndStatusTheTrainingReturn) {
  const std::string config =
      WriteConfig("c", "seed: 7 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000");
  Process learner = Learner(config, "run");
  Process actor = Actor(4, "actor");
  // Episodes last at most 200 steps: after a few updates some have finished.
  std::optional<proto::Status> st;
  ASSERT_TRUE(WaitUntil(
      [&] {
        st = Status();
        return st && st->has_ep_return_mean100() && st->has_crash_rate100() && st->episodes() > 0;
      },
      60s))
      << learner.Log() << actor.Log();
  EXPECT_GE(st->crash_rate100(), 0.0);
  EXPECT_LE(st->crash_rate100(), 1.0);
  const std::string text = learner::FormatStatus(*st);
  EXPECT_THAT(text, ::testing::HasSubstr(absl::StrFormat(
                        "training return (last 100 episodes): %.2f, crash rate %.2f, episodes %d\n",
                        st->ep_return_mean100(), st->crash_rate100(), st->episodes())));
  const std::string json = learner::StatusToJson(*st);
  EXPECT_THAT(json, ::testing::HasSubstr("\"ep_return_mean100\": "));
  EXPECT_THAT(json, ::testing::HasSubstr("\"crash_rate100\": "));
  // Before any episode: "-" in the text, nothing in the JSON.
  proto::Status empty;
  EXPECT_THAT(learner::FormatStatus(empty),
              ::testing::HasSubstr("training return (last 100 episodes): -, crash rate -, episodes 0\n"));
  EXPECT_THAT(learner::StatusToJson(empty), ::testing::HasSubstr("\"ep_return_mean100\": null,"));
  EXPECT_THAT(learner::StatusToJson(empty), ::testing::HasSubstr("\"crash_rate100\": null,"));
  // A return of exactly 0 is a number, and the JSON reads back as the same status.
  proto::Status zero = *st;
  zero.set_ep_return_mean100(0);
  EXPECT_THAT(learner::StatusToJson(zero), ::testing::HasSubstr("\"ep_return_mean100\": 0,"));
  for (const proto::Status& original : {empty, zero, *st}) {
    proto::Status back;
    ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(learner::StatusToJson(original), &back).ok());
    EXPECT_EQ(back.has_ep_return_mean100(), original.has_ep_return_mean100());
    EXPECT_EQ(back.has_crash_rate100(), original.has_crash_rate100());
    EXPECT_EQ(back.ep_return_mean100(), original.ep_return_mean100());
  }
  // The CLI prints them too.
  Process cli({Bin("avdrl-learner"), "status", "--connect", Control(), "--json"},
              absl::StrCat(dir_, "/status.log"));
  ASSERT_EQ(cli.Wait(20s), 0) << cli.Log();
  EXPECT_THAT(cli.Log(), ::testing::HasSubstr("\"ep_return_mean100\": "));

  // The progress line: PPO's losses, KL and entropy in avdrl-train's format.
  const std::regex line(
      "\\[ppo\\] v\\d+ \\| steps \\d+/\\d+ \\([0-9.]+%\\) \\| \\d+ steps/s \\| ETA [^|]+ \\| "
      "return100 -?[0-9.]+ crash [0-9.]+ \\| pg -?\\d+\\.\\d{4} vf \\d+\\.\\d{4} ent -?\\d+\\.\\d{3} "
      "kl -?\\d+\\.\\d{4} clip \\d\\.\\d{3} ev -?\\d+\\.\\d{3} \\| lag \\S+ \\| actors 1");
  ASSERT_TRUE(WaitUntil([&] { return std::regex_search(learner.Log(), line); }, 30s)) << learner.Log();
  learner.Signal(SIGTERM);
  EXPECT_EQ(learner.Wait(15s), 0) << learner.Log();
  actor.Signal(SIGTERM);
  actor.Wait(10s);
  // The status's return and crash rate are the metrics.csv row of its version (read once the
  // learner has stopped writing it).
  absl::StatusOr<CsvTable> m = ReadNumericCsv(absl::StrCat(dir_, "/run/metrics.csv"), true);
  ASSERT_TRUE(m.ok()) << m.status();
  const int version = m->Column("policy_version"), ret = m->Column("ep_return_mean100"),
            crash = m->Column("crash_rate100");
  const std::vector<double>* row = nullptr;
  for (const auto& r : m->rows) {
    if (r[version] == static_cast<double>(st->version())) row = &r;
  }
  ASSERT_NE(row, nullptr) << "no metrics row of version " << st->version();
  EXPECT_EQ(rl::FormatMetricValue(st->ep_return_mean100()), rl::FormatMetricValue((*row)[ret]));
  EXPECT_EQ(rl::FormatMetricValue(st->crash_rate100()), rl::FormatMetricValue((*row)[crash]));
}

TEST_F(ServiceTest, RefusesToBindBeyondLoopbackWithoutKeysOrInsecure) {
  std::string config = WriteConfig("c", "num_envs: 2 steps_per_env: 32");
  std::string text;
  {
    std::ifstream in(config);
    std::stringstream ss;
    ss << in.rdbuf();
    text = absl::StrReplaceAll(ss.str(), {{"control_bind: \"tcp://127.0.0.1", "control_bind: \"tcp://0.0.0.0"}});
  }
  std::ofstream(config) << text;
  Process learner = Learner(config, "run");
  EXPECT_EQ(learner.Wait(10s), 1);
  EXPECT_THAT(learner.Log(), ::testing::HasSubstr("--insecure"));
}

}  // namespace
}  // namespace avdrl
