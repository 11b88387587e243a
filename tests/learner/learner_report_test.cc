// The learner's reporting without a learner: metrics.csv rows (avdrl-train's columns, then the
// service's), the on_update hook's names, the status fields and hook, the progress line.
#include "learner/learner_report.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <unistd.h>

#include "common/util/csv.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "spdlog/sinks/ostream_sink.h"

namespace avdrl::learner {
namespace {

using namespace std::chrono_literals;

class LearnerReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/avdrl_report_" + std::to_string(getpid());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    ASSERT_TRUE(ParseTextProto("train { total_env_steps: 1000 imitation_env_steps: 200 } "
                               "learner { progress_interval_s: 0.1 }",
                               "<test>", &config_)
                    .ok());
    log_ = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::ostream_sink_mt>(lines_));
    log_->set_pattern("%v");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string dir_;
  proto::RunConfig config_;
  std::ostringstream lines_;
  std::shared_ptr<spdlog::logger> log_;
};

TEST_F(LearnerReportTest, RowsHookAndColumnsAgree) {
  std::map<std::string, double> hooked;
  LearnerReporter r(config_, dir_, [&](const std::map<std::string, double>& row) { hooked = row; },
                    nullptr, log_);
  ASSERT_TRUE(r.OpenMetrics(false).ok());
  rl::MetricsRow row;
  row.policy_version = 7;
  row.phase = proto::PHASE_PPO;
  row.policy_loss = -0.25;
  ServiceRow sr;
  sr.SetLags({0, 2, 1});
  sr.actors_alive = 2;
  sr.batches_restarted = 1;
  sr.dropped[static_cast<int>(service::Reject::kDuplicate)] = 3;
  ASSERT_TRUE(r.OnUpdate(row, sr).ok());

  absl::StatusOr<CsvTable> t = ReadNumericCsv(dir_ + "/metrics.csv", true);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->header, LearnerMetricsColumns());
  ASSERT_EQ(t->rows.size(), 1u);
  auto cell = [&](const std::string& c) { return t->rows[0][t->Column(c)]; };
  EXPECT_EQ(cell("policy_version"), 7);
  EXPECT_EQ(cell("policy_loss"), -0.25);
  EXPECT_EQ(cell("lag_min"), 0);
  EXPECT_EQ(cell("lag_mean"), 1);
  EXPECT_EQ(cell("lag_max"), 2);
  EXPECT_EQ(cell("batches_restarted"), 1);
  EXPECT_EQ(cell("dropped_duplicate"), 3);
  EXPECT_EQ(cell("dropped_parse"), 0);
  EXPECT_TRUE(std::isnan(cell("imitation_loss")));
  // The hook sees the same values under the same names.
  EXPECT_EQ(hooked.size(), LearnerMetricsColumns().size());
  EXPECT_EQ(hooked.at("lag_max"), 2);
  EXPECT_EQ(hooked.at("dropped_duplicate"), 3);
  // No lags (no chunks): NaN, not 0.
  ServiceRow empty;
  empty.SetLags({});
  EXPECT_TRUE(std::isnan(empty.lag_mean));
}

TEST_F(LearnerReportTest, StatusHasTheCountersAndNoReturnBeforeAnEpisode) {
  int hooks = 0;
  LearnerReporter r(config_, dir_, nullptr, [&](const proto::Status&) { ++hooks; }, log_);
  LearnerState state(8, 1s);
  proto::TrainingCounters c;
  c.set_phase(proto::PHASE_PPO);
  c.set_policy_version(4);
  c.set_env_steps(300);
  c.set_imitation_env_steps(200);
  c.set_episodes(9);
  r.OnCheckpoint(dir_ + "/checkpoints/ckpt-4.pb", 4, {2, 4});
  r.UpdateStatus(&state, c, false);
  EXPECT_EQ(state.status.version(), 4);
  EXPECT_EQ(state.status.env_steps(), 500);
  EXPECT_EQ(state.status.target_env_steps(), 1200);
  EXPECT_EQ(state.status.last_checkpoint_version(), 4);
  EXPECT_EQ(state.status.checkpoint_versions_size(), 2);
  EXPECT_EQ(state.status.run_dir(), dir_);
  EXPECT_FALSE(state.status.has_ep_return_mean100());
  EXPECT_EQ(hooks, 1);
  r.UpdateStatus(&state, c, false);
  EXPECT_EQ(hooks, 1) << "at most every 100 ms";
  r.UpdateStatus(&state, c, true);
  EXPECT_EQ(hooks, 2) << "and always when done";
  EXPECT_TRUE(state.status.done());

  ASSERT_TRUE(r.OpenMetrics(false).ok());
  rl::MetricsRow row;
  row.ep_return_mean100 = 12.5;
  row.crash_rate100 = 0.25;
  ASSERT_TRUE(r.OnUpdate(row, ServiceRow()).ok());
  r.UpdateStatus(&state, c, false);
  EXPECT_EQ(state.status.ep_return_mean100(), 12.5);
  EXPECT_EQ(state.status.crash_rate100(), 0.25);
}

TEST_F(LearnerReportTest, TheProgressLineNamesPhaseStepsLossesAndLags) {
  LearnerReporter r(config_, dir_, nullptr, nullptr, log_);
  ASSERT_TRUE(r.OpenMetrics(false).ok());
  proto::TrainingCounters c;
  c.set_phase(proto::PHASE_PPO);
  c.set_policy_version(3);
  c.set_env_steps(400);
  c.set_imitation_env_steps(200);
  rl::MetricsRow row;
  row.phase = proto::PHASE_PPO;
  row.policy_loss = 0.5;
  ServiceRow sr;
  sr.SetLags({1, 1});
  ASSERT_TRUE(r.OnUpdate(row, sr).ok());
  rl::EpisodeWindow window;
  r.MaybeProgress(c, window, 600, 2);
  EXPECT_EQ(lines_.str(), "") << "not before progress_interval_s";
  std::this_thread::sleep_for(150ms);
  r.MaybeProgress(c, window, 600, 2);
  const std::string line = lines_.str();
  EXPECT_NE(line.find("[ppo] v3 | steps 600/1200 (50.0%)"), std::string::npos) << line;
  EXPECT_NE(line.find("pg 0.5000"), std::string::npos) << line;
  EXPECT_NE(line.find("lag 1/1.0/1 | actors 2"), std::string::npos) << line;
  EXPECT_GT(r.steps_per_s(), 0);
}

}  // namespace
}  // namespace avdrl::learner
