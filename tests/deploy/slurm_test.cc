// deploy/slurm/avdrl.sbatch on a real Slurm cluster started by the test from Debian's packages
// (munged, slurmctld and two slurmd on this machine, every file in a temporary folder; the settings
// of docs/deployment.md section 3.1). The heterogeneous job trains with CURVE on, gets the USR1 that
// --signal=B:USR1@90 sends before a time limit, checkpoints, requeues itself, and the rerun resumes
// from that checkpoint. Skipped (with the reason) where Slurm is not installed or cannot start.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <regex>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/rl/checkpoint.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/deploy/deploy_util.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::Bin;
using testing::FindTool;
using testing::FreePort;
using testing::Process;
using testing::ReadText;
using testing::RunCommand;
using testing::WaitUntil;
using testing::WriteText;
using testing::FreePortBlock;

constexpr const char* kTools[] = {"munged", "slurmctld", "slurmd", "sbatch", "scontrol", "sinfo", "scancel", "srun"};

class SlurmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (geteuid() != 0) GTEST_SKIP() << "Slurm test skipped: it runs the daemons as root (SlurmUser=root)";
    for (const char* t : kTools) {
      std::optional<std::string> p = FindTool(t);
      if (!p) {
        GTEST_SKIP() << "Slurm test skipped: '" << t
                     << "' is not installed (scripts/setup.sh installs slurmctld slurmd slurm-client munge)";
      }
      tools_[t] = *p;
    }
    reaper_ = std::make_unique<testing::ChildReaper>();
    dir_ = testing::MakeTempDir("avdrl_slurm");
    for (const char* d : {"munge", "spool/n1", "spool/n2", "state", "log", "keys"}) {
      std::filesystem::create_directories(absl::StrCat(dir_, "/", d));
    }
    std::filesystem::permissions(absl::StrCat(dir_, "/munge"), std::filesystem::perms(0711));
    std::string started = StartCluster();
    if (!started.empty()) GTEST_SKIP() << "Slurm test skipped: the cluster did not start: " << started;
  }

  void TearDown() override {
    if (!dir_.empty() && started_) {
      if (!job_.empty()) RunCommand({tools_["scancel"], job_}, 10s);
      WaitUntil([&] { return job_.empty() || Job("JobState").empty(); }, 15s);
      RunCommand({tools_["scontrol"], "shutdown"}, 10s);
      for (Process* p : {&slurmctld_, &slurmd1_, &slurmd2_}) {
        if (!p->Wait(10s)) p->Signal(SIGTERM);
        p->Wait(5s);
      }
    }
    munged_.Signal(SIGTERM);
    munged_.Wait(5s);
    slurmctld_ = Process();
    slurmd1_ = Process();
    slurmd2_ = Process();
    munged_ = Process();
    reaper_.reset();  // anything the daemons left behind (job steps)
    unsetenv("SLURM_CONF");
    if (!dir_.empty()) {
      if (HasFailure() || getenv("AVDRL_KEEP_TEST_DIRS") != nullptr) {
        std::cerr << "kept " << dir_ << " for inspection\n";
      } else {
        std::filesystem::remove_all(dir_);
      }
    }
  }

  std::string Path(const std::string& name) const { return absl::StrCat(dir_, "/", name); }

  // A field of `scontrol show job` (its first component's, for a heterogeneous job); empty when
  // the job is gone or finished.
  std::string Job(const std::string& field) {
    const std::string out = RunCommand({tools_["scontrol"], "show", "job", job_}, 10s).output;
    std::smatch m;
    const std::regex re(field + "=([^ \n]*)");
    if (!std::regex_search(out, m, re)) return "";
    const std::string v = m[1];
    return (v == "COMPLETED" || v == "CANCELLED" || v == "FAILED" || v == "TIMEOUT") ? "" : v;
  }

  // Writes slurm.conf (two virtual nodes: a heterogeneous job needs two NodeNames) and starts
  // munged, slurmctld and the two slurmd. Empty on success, else why not.
  std::string StartCluster() {
    char host[256] = {0};
    gethostname(host, sizeof(host) - 1);
    std::string shorthost = std::string(host).substr(0, std::string(host).find('.'));
    const int ctld = FreePortBlock(3), n1 = ctld + 1, n2 = ctld + 2;
    const std::string conf = absl::StrCat(
        "ClusterName=avdrltest\n", "SlurmctldHost=", shorthost, "(127.0.0.1)\n",
        "SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\n", "AuthInfo=socket=", Path("munge/munge.socket"),
        ",cred_expire=5\n", "CredType=cred/munge\n", "SlurmctldPort=", ctld, "\nSlurmdPort=", n1, "\n",
        "StateSaveLocation=", Path("state"), "\nSlurmdSpoolDir=", Path("spool/%n"), "\n",
        "SlurmctldPidFile=", Path("slurmctld.pid"), "\nSlurmdPidFile=", Path("slurmd-%n.pid"), "\n",
        "SlurmctldLogFile=", Path("log/slurmctld.log"), "\nSlurmdLogFile=", Path("log/slurmd-%n.log"), "\n",
        "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\n"
        "SelectTypeParameters=CR_Core\nJobAcctGatherType=jobacct_gather/none\n"
        "AccountingStorageType=accounting_storage/none\nMpiDefault=none\nMailProg=/bin/true\n"
        "SlurmdParameters=config_overrides\nReturnToService=2\nSchedulerType=sched/backfill\n"
        "SchedulerParameters=bf_interval=1\nMinJobAge=300\nKillWait=5\nInactiveLimit=0\nSlurmdTimeout=60\n",
        "NodeName=n1 NodeHostname=", shorthost, " NodeAddr=127.0.0.1 Port=", n1, " CPUs=4 State=UNKNOWN\n",
        "NodeName=n2 NodeHostname=", shorthost, " NodeAddr=127.0.0.1 Port=", n2, " CPUs=4 State=UNKNOWN\n",
        "PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n");
    WriteText(Path("slurm.conf"), conf);
    setenv("SLURM_CONF", Path("slurm.conf").c_str(), 1);
    std::string key(1024, '\0');
    {
      std::ifstream rnd("/dev/urandom", std::ios::binary);
      rnd.read(key.data(), static_cast<std::streamsize>(key.size()));
    }
    WriteText(Path("munge/munge.key"), key);
    std::filesystem::permissions(Path("munge/munge.key"), std::filesystem::perms(0400));
    munged_ = Process({tools_["munged"], "--foreground", "--force", "--socket=" + Path("munge/munge.socket"),
                       "--key-file=" + Path("munge/munge.key"), "--pid-file=" + Path("munge/munged.pid"),
                       "--log-file=" + Path("log/munged.log"), "--seed-file=" + Path("munge/munged.seed")},
                      Path("log/munged.out"));
    if (!WaitUntil([&] { return std::filesystem::exists(Path("munge/munge.socket")); }, 15s)) {
      return absl::StrCat("munged did not create its socket: ", munged_.Log(), ReadText(Path("log/munged.log")));
    }
    slurmctld_ = Process({tools_["slurmctld"], "-D", "-f", Path("slurm.conf")}, Path("log/slurmctld.out"));
    slurmd1_ = Process({tools_["slurmd"], "-D", "-f", Path("slurm.conf"), "-N", "n1"}, Path("log/slurmd1.out"));
    slurmd2_ = Process({tools_["slurmd"], "-D", "-f", Path("slurm.conf"), "-N", "n2"}, Path("log/slurmd2.out"));
    started_ = true;
    const bool idle = WaitUntil(
        [&] {
          if (!slurmctld_.Running() || !slurmd1_.Running() || !slurmd2_.Running()) return true;
          const std::string out = RunCommand({tools_["sinfo"], "-h", "-N", "-o", "%T"}, 10s).output;
          return out == "idle\nidle\n";
        },
        30s);
    if (!idle || !slurmctld_.Running() || !slurmd1_.Running() || !slurmd2_.Running()) {
      return absl::StrCat("nodes not idle; slurmctld.log:\n", ReadText(Path("log/slurmctld.log")),
                          "\nslurmd-n1.log:\n", ReadText(Path("log/slurmd-n1.log")));
    }
    return "";
  }

  int64_t LatestVersion() {
    auto ck = rl::ReadCheckpoint(Path("run/checkpoints/latest.pb"));
    return ck.ok() ? ck->counters().policy_version() : -1;
  }

  std::map<std::string, std::string> tools_;
  std::unique_ptr<testing::ChildReaper> reaper_;
  std::string dir_;
  bool started_ = false;
  Process munged_, slurmctld_, slurmd1_, slurmd2_;
  std::string job_;
};

TEST_F(SlurmTest, HeterogeneousJobCheckpointsOnUsr1RequeuesAndResumes) {
  // CURVE keys, as a real job would use them.
  const std::string source = AVDRL_SOURCE_DIR;
  testing::CommandResult keys =
      RunCommand({source + "/deploy/slurm/make_keys.sh", Path("keys"), "--bin", std::string(AVDRL_BINARY_DIR) + "/bin"}, 30s);
  ASSERT_EQ(keys.code, 0) << keys.output;
  WriteText(Path("run.pbtxt"),
            "sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }\n"
            "model { architecture: ARCH_MLP }\nppo { num_epochs: 2 }\n"
            "train { seed: 7 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000 checkpoint_every_updates: 2 }\n"
            "learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 progress_interval_s: 1 }\n"
            "actor { request_timeout_s: 1 reconnect_max_s: 1 }\n");
  const int port = FreePortBlock(4);  // trajectories, weights, control, metrics
  std::vector<std::string> submit = {
      "/usr/bin/env", "-C", dir_,
      absl::StrCat("AVDRL_BIN=", AVDRL_BINARY_DIR, "/bin"),
      "AVDRL_RUN_DIR=" + Path("run"), "AVDRL_CONFIG=" + Path("run.pbtxt"), "AVDRL_ENVS_PER_ACTOR=2",
      absl::StrCat("AVDRL_PORT_BASE=", port), "AVDRL_KEYS=" + Path("keys"),
      tools_["sbatch"], "--parsable", source + "/deploy/slurm/avdrl.sbatch"};
  testing::CommandResult sb = RunCommand(submit, 30s);
  ASSERT_EQ(sb.code, 0) << sb.output;
  job_ = std::string(absl::StripAsciiWhitespace(sb.output.substr(0, sb.output.find(';'))));
  int job_number = 0;
  ASSERT_TRUE(absl::SimpleAtoi(job_, &job_number)) << sb.output;
  const std::string out_file = Path(absl::StrCat("avdrl-", job_, ".out"));

  // A few updates and a checkpoint (every 2 updates); a job that ends first fails at once.
  WaitUntil([&] { return LatestVersion() >= 4 || Job("JobState").empty(); }, 120s);
  ASSERT_GE(LatestVersion(), 4)
      << "job " << job_ << " state " << Job("JobState") << "\n" << ReadText(out_file)
      << ReadText(Path("run/learner.log")) << ReadText(Path("log/slurmctld.log"));
  EXPECT_THAT(ReadText(out_file), HasSubstr("(restart 0): learner on n1 (127.0.0.1)"));
  EXPECT_THAT(ReadText(Path("run/learner.log")), HasSubstr("CURVE on"));
  const int64_t v_before = LatestVersion();

  // What --signal=B:USR1@90 does 90 s before the time limit: USR1 to the batch shell only.
  testing::CommandResult sig = RunCommand({tools_["scancel"], "--batch", "--signal=USR1", job_}, 10s);
  ASSERT_EQ(sig.code, 0) << sig.output;
  // The job requeues itself and runs again (cred_expire=5 s; poke the scheduler at most once a
  // second while the job is pending).
  auto last_kick = std::chrono::steady_clock::now() - 1s;
  ASSERT_TRUE(WaitUntil(
      [&] {
        const std::string state = Job("JobState");
        if (state == "RUNNING" && Job("Restarts") == "1") return true;
        if (state == "PENDING" && std::chrono::steady_clock::now() - last_kick >= 1s) {
          RunCommand({tools_["scontrol"], "update", absl::StrCat("JobId=", job_), "Comment=kick"}, 10s);
          last_kick = std::chrono::steady_clock::now();
        }
        return false;
      },
      180s))
      << "state " << Job("JobState") << " restarts " << Job("Restarts") << "\n" << ReadText(out_file);
  const std::string out1 = ReadText(out_file);
  EXPECT_THAT(out1, HasSubstr("USR1: asking the learner for a checkpoint"));
  EXPECT_THAT(out1, HasSubstr("checkpoint written"));
  EXPECT_THAT(out1, HasSubstr(absl::StrCat("requeueing job ", job_)));
  // The checkpoint the USR1 asked for, identified by its policy version (a file's identity, its
  // inode, is reused by the next atomic write): the first "checkpoint .../ckpt-<version>.pb" line
  // after "checkpoint requested (signal)" in the first run's log, no older than latest.pb was
  // before the signal.
  int64_t v_signal = -1;
  EXPECT_TRUE(WaitUntil(
      [&] {
        const std::string log = ReadText(Path("run/learner.log"));
        const size_t asked = log.find("checkpoint requested (signal)");
        if (asked == std::string::npos) return false;
        std::smatch m;
        static const std::regex re("checkpoint \\S+/ckpt-(\\d+)\\.pb");
        const std::string after = log.substr(asked);
        if (!std::regex_search(after, m, re)) return false;
        v_signal = std::stoll(m[1]);
        return true;
      },
      60s))
      << ReadText(Path("run/learner.log"));
  EXPECT_GE(v_signal, v_before);

  // The rerun resumes from the run's latest checkpoint and trains on.
  int64_t v_resumed = -1;
  WaitUntil(
      [&] {
        std::smatch m;
        const std::string log = ReadText(Path("run/learner.log"));
        static const std::regex re("resumed \\S+latest\\.pb at policy version (\\d+)");
        if (!std::regex_search(log, m, re)) return Job("JobState").empty();  // ended: fail now
        v_resumed = std::stoll(m[1]);
        return LatestVersion() >= v_resumed + 2 || Job("JobState").empty();
      },
      120s);
  ASSERT_TRUE(v_resumed >= 0 && LatestVersion() >= v_resumed + 2)
      << "resumed at " << v_resumed << ", latest " << LatestVersion() << "\n" << ReadText(out_file) << ReadText(Path("run/learner.log"));
  const std::string llog = ReadText(Path("run/learner.log"));
  EXPECT_THAT(llog, HasSubstr("--auto-resume: no checkpoint in the run dir, starting the run"));
  EXPECT_THAT(llog, HasSubstr("checkpoint requested (signal)"));
  EXPECT_THAT(llog, HasSubstr("--auto-resume: continuing the run"));
  EXPECT_THAT(ReadText(out_file), HasSubstr("(restart 1)"));
  EXPECT_GE(v_resumed, v_before);
  EXPECT_GE(v_resumed, v_signal);  // the signal's checkpoint or the SIGTERM's, never older
  // ...which the first run wrote.
  const std::string run1 = llog.substr(0, llog.find("--auto-resume: continuing the run"));
  EXPECT_THAT(run1, HasSubstr(absl::StrFormat("checkpoints/ckpt-%010d.pb", v_resumed))) << v_resumed;

  // metrics.csv: one row per version, in order; the rerun's rows start right after the resumed
  // version (a version run 1 trained past its last checkpoint may appear twice, never one missing).
  std::vector<int64_t> versions;
  {
    std::istringstream csv(ReadText(Path("run/metrics.csv")));
    std::string line;
    std::getline(csv, line);
    std::vector<std::string> header = absl::StrSplit(line, ',');
    const size_t col = std::find(header.begin(), header.end(), "policy_version") - header.begin();
    ASSERT_LT(col, header.size());
    while (std::getline(csv, line)) {
      std::vector<std::string> cells = absl::StrSplit(line, ',');
      double v = 0;
      ASSERT_TRUE(col < cells.size() && absl::SimpleAtod(cells[col], &v)) << line;
      versions.push_back(static_cast<int64_t>(v));
    }
  }
  ASSERT_GE(versions.size(), 4u);
  EXPECT_EQ(versions.front(), 1);
  int drops = 0;
  bool resumed_row = false;
  for (size_t i = 1; i < versions.size(); ++i) {
    if (versions[i] == versions[i - 1] + 1) {
      resumed_row |= versions[i] == v_resumed + 1;
      continue;
    }
    ++drops;
    EXPECT_EQ(versions[i], v_resumed + 1) << "row " << i;
    EXPECT_GT(versions[i - 1], v_resumed) << "row " << i;
    resumed_row = true;
  }
  EXPECT_LE(drops, 1);
  EXPECT_TRUE(resumed_row);

  // Cancelling ends everything (the learner writes a final checkpoint on the SIGTERM).
  ASSERT_EQ(RunCommand({tools_["scancel"], job_}, 10s).code, 0);
  ASSERT_TRUE(WaitUntil([&] { return Job("JobState").empty(); }, 60s)) << Job("JobState");
  EXPECT_TRUE(WaitUntil([&] { return ReadText(Path("run/learner.log")).find("stopped after") != std::string::npos; }, 20s))
      << ReadText(Path("run/learner.log"));
  job_.clear();
}

}  // namespace
}  // namespace avdrl
