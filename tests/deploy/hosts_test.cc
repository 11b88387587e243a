// deploy/hosts/run.sh with ssh replaced by a stand-in that runs the command on this machine
// (tests/deploy/fake_ssh.sh; no sshd is involved): the learner and three actors named in a hosts
// file start with CURVE keys, train to the end, and every log is collected; Ctrl-C stops them all by
// their pids with a final checkpoint. Real ssh to other machines was not exercised.
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/rl/checkpoint.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/deploy/deploy_util.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::Process;
using testing::ReadText;
using testing::WaitUntil;

class HostsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("avdrl_hosts");
    const testing::CommandResult keys = testing::RunCommand(
        {std::string(AVDRL_SOURCE_DIR) + "/deploy/slurm/make_keys.sh", Path("keys"), "--bin",
         std::string(AVDRL_BINARY_DIR) + "/bin"},
        30s);
    ASSERT_EQ(keys.code, 0) << keys.output;
    testing::WriteText(Path("hosts"),
                       "# a test cluster\nlearner hostA 127.0.0.1\nactor hostB 2 1\nactor hostC 1 1 2\n");
    port_ = testing::FreePortBlock(4);  // run.sh binds port_ + 0..3 (the last for metrics)
  }
  void TearDown() override {
    reaper_.KillAll();
    if (!HasFailure()) std::filesystem::remove_all(dir_);
  }
  std::string Path(const std::string& n) const { return absl::StrCat(dir_, "/", n); }
  std::vector<std::string> Launch(int64_t total_steps) {
    testing::WriteText(Path("c.pbtxt"),
                       "sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
                       "model { architecture: ARCH_MLP }\nppo { num_epochs: 2 }\n"
                       "train { seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: " +
                           std::to_string(total_steps) + " }\n"
                           "learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 }\n");
    return {"/usr/bin/env", "FAKE_SSH_LOG=" + Path("fake_ssh.log"), std::string(AVDRL_SOURCE_DIR) + "/deploy/hosts/run.sh",
            "--hosts", Path("hosts"), "--config", Path("c.pbtxt"), "--run-dir", Path("run"), "--keys", Path("keys"),
            "--bin", std::string(AVDRL_BINARY_DIR) + "/bin", "--port-base", std::to_string(port_), "--logs",
            Path("logs"), "--ssh", std::string(AVDRL_SOURCE_DIR) + "/tests/deploy/fake_ssh.sh -o BatchMode=yes"};
  }
  int64_t Version() {
    auto ck = rl::ReadCheckpoint(Path("run/checkpoints/latest.pb"));
    return ck.ok() ? ck->counters().policy_version() : -1;
  }

  testing::ChildReaper reaper_;  // the remote processes are grandchildren
  std::string dir_;
  int port_ = 0;
};

TEST_F(HostsTest, TrainsToTheEndAndCollectsEveryLog) {
  Process run(Launch(768), Path("run.out"));
  ASSERT_EQ(run.Wait(120s), 0) << run.Log() << ReadText(Path("logs/learner.log"));
  auto ck = rl::ReadCheckpoint(Path("run/checkpoints/latest.pb"));
  ASSERT_TRUE(ck.ok()) << ck.status();
  EXPECT_EQ(ck->counters().env_steps(), 768);
  // Each process went to its host, with the keys.
  const std::string ssh = ReadText(Path("fake_ssh.log"));
  EXPECT_THAT(ssh, HasSubstr("hostA echo \"avdrl-pid $$\"; exec"));
  EXPECT_THAT(ssh, HasSubstr("--curve-allow"));
  EXPECT_EQ(std::count(ssh.begin(), ssh.end(), '\n'), 4 + 2) << ssh;  // 4 starts + 2 `cat`s
  const std::string learner = ReadText(Path("logs/learner.log"));
  EXPECT_THAT(learner, HasSubstr("CURVE on"));
  EXPECT_THAT(learner, HasSubstr("done after 768 PPO env steps"));
  for (const char* a : {"actor-hostB-1", "actor-hostC-1", "actor-hostC-2"}) {
    const std::string log = ReadText(Path(absl::StrCat("logs/", a, ".log")));
    EXPECT_THAT(log, HasSubstr("registered with tcp://127.0.0.1:")) << a << "\n" << log;
    EXPECT_THAT(log, HasSubstr("the learner has finished training; exiting")) << a;
  }
  EXPECT_THAT(ReadText(Path("logs/run-learner.log")), HasSubstr("done after 768 PPO env steps"));
  EXPECT_THAT(ReadText(Path("logs/metrics.csv")), HasSubstr("policy_version"));
  EXPECT_TRUE(WaitUntil([] { return testing::ChildReaper::Children().empty(); }, 10s));
}

TEST_F(HostsTest, SigtermStopsEveryProcessWithAFinalCheckpoint) {
  Process run(Launch(100000000), Path("run.out"));
  ASSERT_TRUE(WaitUntil([&] { return Version() >= 0 || !run.Running(); }, 60s)) << run.Log();
  ASSERT_TRUE(WaitUntil(
      [&] { return ReadText(Path("logs/learner.log")).find("actors 3") != std::string::npos || !run.Running(); }, 60s))
      << ReadText(Path("logs/learner.log"));
  ASSERT_TRUE(run.Running()) << run.Log();
  run.Signal(SIGTERM);
  EXPECT_EQ(run.Wait(60s), 130) << run.Log();
  EXPECT_THAT(ReadText(Path("logs/learner.log")), HasSubstr("stopped after"));
  EXPECT_GE(Version(), 1);
  EXPECT_TRUE(WaitUntil([] { return testing::ChildReaper::Children().empty(); }, 10s))
      << "processes left behind by run.sh";
  for (const char* a : {"actor-hostB-1", "actor-hostC-1", "actor-hostC-2"}) {
    EXPECT_THAT(ReadText(Path(absl::StrCat("logs/", a, ".log"))), HasSubstr("chunks sent")) << a;
  }
}

}  // namespace
}  // namespace avdrl
