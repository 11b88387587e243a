// A learner that cannot start must leave the run dir alone: nothing in it is written before the
// run dir's lock and the socket binds succeed (a second learner pointed at a live run once rewrote
// that run's config.pbtxt before failing to bind its ports).
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "common/rl/config.h"
#include "common/rl/trainer.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "learner/learner.h"
#include "spdlog/sinks/null_sink.h"
#include "zmq.hpp"

namespace avdrl::learner {
namespace {

namespace fs = std::filesystem;

std::shared_ptr<spdlog::logger> QuietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Every file under dir with its bytes.
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = Slurp(e.path());
  }
  return files;
}

class LearnerStartTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("avdrl_learner_start_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    const absl::Status s = ParseTextProto(R"pb(
      sim { lanes_count: 3 vehicles_count: 20 policy_frequency_hz: 5 duration_s: 10 }
      model { architecture: ARCH_MLP mlp_hidden_size: 32 feature_size: 16 head_hidden_size: 16 }
      ppo { minibatch_size: 32 num_epochs: 2 }
      train { seed: 3 num_envs: 2 steps_per_env: 32 total_env_steps: 128
              checkpoint_every_updates: 1 keep_checkpoints: 2 }
      learner { chunk_steps: 32 trajectory_bind: "tcp://127.0.0.1:*" weights_bind: "tcp://127.0.0.1:*" }
    )pb", "<test>", &config_);
    ASSERT_TRUE(s.ok()) << s;
    ASSERT_TRUE(rl::ValidateRunConfig(config_).ok());
    // Another process's socket holds the control port.
    squatter_.bind("tcp://127.0.0.1:*");
    const std::string ep = squatter_.get(zmq::sockopt::last_endpoint);
    config_.mutable_learner()->set_control_bind(ep);
    ASSERT_TRUE(ValidateServiceConfig(config_).ok()) << ValidateServiceConfig(config_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  absl::Status StartLearner(bool resume, bool* log_opened) {
    LearnerOptions o;
    o.run_dir = dir_.string();
    o.resume = resume;
    std::atomic<bool> stop{false};
    o.stop = &stop;
    o.on_run_dir_ready = [log_opened] { *log_opened = true; };
    return RunLearner(config_, o,
                      service::NewZmqLearnerTransport(
                          service::LearnerTransportOptions::FromConfig(config_.learner())),
                      QuietLog());
  }

  fs::path dir_;
  proto::RunConfig config_;
  zmq::context_t squatter_ctx_;
  zmq::socket_t squatter_{squatter_ctx_, zmq::socket_type::router};
};

TEST_F(LearnerStartTest, AFreshRunThatCannotBindWritesNothing) {
  bool opened = false;
  const absl::Status s = StartLearner(false, &opened);
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
  EXPECT_NE(s.message().find(config_.learner().control_bind()), std::string::npos) << s;
  EXPECT_FALSE(opened);
  std::map<std::string, std::string> files = Snapshot(dir_);
  files.erase(".lock");  // the lock file is how the dir is owned
  EXPECT_TRUE(files.empty()) << "wrote " << files.begin()->first;
}

TEST_F(LearnerStartTest, AResumeThatCannotBindLeavesTheRunAsItWas) {
  // A finished run with a temporary of an interrupted write and metrics rows past its latest
  // checkpoint: a started resume would remove the one and cut the other.
  {
    rl::TrainerOptions t;
    t.run_dir = dir_.string();
    ASSERT_TRUE(rl::RunTraining(config_, t, QuietLog()).ok());
  }
  std::ofstream(dir_ / "checkpoints" / ".ckpt-9.pb.tmpA1b2C3") << "torn";
  {
    std::ofstream m(dir_ / "metrics.csv", std::ios::app);
    m << "99999";
    for (int i = 1; i < 31; ++i) m << ",0";
    m << "\n";
  }
  const std::map<std::string, std::string> before = Snapshot(dir_);
  bool opened = false;
  const absl::Status s = StartLearner(true, &opened);
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
  EXPECT_FALSE(opened);
  std::map<std::string, std::string> after = Snapshot(dir_);
  EXPECT_EQ(after.size(), before.size());
  for (const auto& [name, bytes] : before) {
    EXPECT_EQ(after[name], bytes) << name << " changed";
  }
}

}  // namespace
}  // namespace avdrl::learner
