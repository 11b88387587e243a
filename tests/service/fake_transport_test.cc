// The learner and its actors in one process over the in-memory transport (common/service/
// fake_transport.h): without faults the run equals avdrl-train's bit for bit; with chunks lost,
// duplicated, reordered and corrupted on the way it still finishes, every bad chunk counted by
// its reason and none trained on twice.
#include <atomic>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "actor/actor.h"
#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/rl/trainer.h"
#include "common/service/fake_transport.h"
#include "common/util/csv.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "learner/learner.h"
#include "spdlog/sinks/null_sink.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;

std::shared_ptr<spdlog::logger> QuietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

class FakeTransportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/avdrl_fake_" + std::to_string(getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  proto::RunConfig Config(const std::string& learner_extra = "", int total_env_steps = 768) {
    proto::RunConfig c;
    const absl::Status s = ParseTextProto(
        absl::StrCat("sim { lanes_count: 3 vehicles_count: 15 policy_frequency_hz: 5 }\n"
                     "model { architecture: ARCH_MLP }\n"
                     "ppo { num_epochs: 2 }\n"
                     "train { seed: 5 num_envs: 4 steps_per_env: 32 total_env_steps: ", total_env_steps, " }\n"
                     "learner { chunk_steps: 16 progress_interval_s: 0.5 heartbeat_interval_s: 0.2 "
                     "heartbeat_liveness: 5 ",
                     learner_extra, " }\n"),
        "<test>", &c);
    EXPECT_TRUE(s.ok()) << s;
    EXPECT_TRUE(rl::ValidateRunConfig(c).ok()) << rl::ValidateRunConfig(c);
    EXPECT_TRUE(learner::ValidateServiceConfig(c).ok()) << learner::ValidateServiceConfig(c);
    return c;
  }

  // Trains `config` with the learner and two actors of 2 env copies each over `net`; returns the
  // learner's status. Every thread is bounded: the actors give up without a learner, and the test
  // stops the learner after `limit`.
  absl::Status Serve(const proto::RunConfig& config, service::FakeNetwork* net, const std::string& run,
                     std::chrono::seconds limit = 60s) {
    std::atomic<bool> stop{false}, actors_stop{false};
    learner::LearnerOptions lo;
    lo.run_dir = absl::StrCat(dir_, "/", run);
    lo.stop = &stop;
    absl::Status learner_status;
    std::thread learner_thread([&] {
      learner_status = learner::RunLearner(config, lo, net->NewLearnerTransport(), QuietLog());
    });
    std::vector<std::thread> actors;
    std::vector<absl::Status> actor_status(2);
    for (int i = 0; i < 2; ++i) {
      actors.emplace_back([&, i] {
        actor::ActorOptions ao;
        ao.learner = "fake://learner";
        ao.num_envs = 2;
        ao.give_up_after = 10s;
        actor::Actor a(net->NewActorTransport(), ao);
        actor_status[i] = a.Run(&actors_stop);
      });
    }
    const auto deadline = std::chrono::steady_clock::now() + limit;
    // The learner returns when training is done (or when stopped at the limit).
    std::thread watchdog([&] {
      while (!stop.load() && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(20ms);
      stop = true;
    });
    learner_thread.join();
    const bool timed_out = std::chrono::steady_clock::now() >= deadline;
    stop = true;
    watchdog.join();
    actors_stop = true;
    for (std::thread& t : actors) t.join();
    if (timed_out) return absl::DeadlineExceededError("the run did not finish in time");
    for (const absl::Status& s : actor_status) EXPECT_TRUE(s.ok()) << s;
    return learner_status;
  }

  proto::Checkpoint Final(const std::string& run) {
    absl::StatusOr<proto::Checkpoint> c =
        rl::ReadCheckpoint(absl::StrCat(dir_, "/", run, "/checkpoints/latest.pb"));
    EXPECT_TRUE(c.ok()) << c.status();
    return c.ok() ? *c : proto::Checkpoint();
  }

  // The last row's value of a learner metrics column.
  double LastMetric(const std::string& run, const std::string& column) {
    absl::StatusOr<CsvTable> t = ReadNumericCsv(absl::StrCat(dir_, "/", run, "/metrics.csv"), true);
    EXPECT_TRUE(t.ok()) << t.status();
    if (!t.ok() || t->rows.empty()) return -1;
    for (size_t i = 0; i < t->header.size(); ++i) {
      if (t->header[i] == column) return t->rows.back()[i];
    }
    ADD_FAILURE() << "no column " << column;
    return -1;
  }

  std::string dir_;
};

TEST_F(FakeTransportTest, WithoutFaultsTheServiceEqualsAvdrlTrain) {
  const proto::RunConfig config = Config();
  service::FakeNetwork net;
  ASSERT_TRUE(Serve(config, &net, "service", 60s).ok());
  rl::TrainerOptions o;
  o.run_dir = absl::StrCat(dir_, "/train");
  ASSERT_TRUE(rl::RunTraining(config, o, QuietLog()).ok());
  const proto::Checkpoint a = Final("service"), b = Final("train");
  ASSERT_EQ(a.parameters_size(), b.parameters_size());
  EXPECT_TRUE(std::equal(a.parameters().begin(), a.parameters().end(), b.parameters().begin()));
  EXPECT_EQ(a.counters().env_steps(), 768);
  EXPECT_EQ(LastMetric("service", "batches_restarted"), 0);
  EXPECT_GT(net.counts().chunks_sent, 0);
  EXPECT_GT(net.counts().broadcasts, 0);
}

TEST_F(FakeTransportTest, LostDuplicatedReorderedAndCorruptedChunksNeverStopTheRun) {
  // Synchronous mode: a lost (or rejected) chunk would leave its batch waiting; the batch is begun
  // again after learner.batch_timeout_s.
  const proto::RunConfig config = Config("batch_timeout_s: 0.3", 1536);
  service::FakeNetwork net;
  net.SetChunkFaults({/*drop=*/0.08, /*duplicate=*/0.15, /*corrupt=*/0.1, /*reorder=*/0.1, /*seed=*/11});
  ASSERT_TRUE(Serve(config, &net, "faulty", 90s).ok());
  const service::FakeNetworkCounts n = net.counts();
  EXPECT_GT(n.dropped, 0) << "the faults were injected";
  EXPECT_GT(n.duplicated + n.corrupted + n.reordered, 3);
  const proto::Checkpoint c = Final("faulty");
  EXPECT_EQ(c.counters().env_steps(), 1536);
  EXPECT_EQ(c.counters().updates(), 12);  // every batch trained once: 1536 / (4 x 32)
  for (float p : c.parameters()) ASSERT_TRUE(std::isfinite(p));
  if (n.duplicated > 0) {
    EXPECT_GT(LastMetric("faulty", "dropped_duplicate"), 0);
  }
  // A lost chunk leaves its batch incomplete until it is begun again. (A corrupted one may still
  // decode to a valid chunk: integrity on the wire is TCP's; the learner checks shapes and values.)
  if (n.dropped > 0) {
    EXPECT_GT(LastMetric("faulty", "batches_restarted"), 0);
  }
  // Every chunk that arrived was counted: accepted into a batch, or rejected with a reason.
  double rejected = 0;
  for (const char* r : {"dropped_parse", "dropped_shape", "dropped_duplicate", "dropped_stale",
                        "dropped_protocol", "dropped_unknown_actor", "dropped_sequence_jump",
                        "dropped_wrong_range", "dropped_future_version", "dropped_non_finite"}) {
    const double v = LastMetric("faulty", r);
    if (v > 0) rejected += v;
  }
  EXPECT_GT(rejected, 0);
}

TEST_F(FakeTransportTest, AsynchronousModeTrainsOnWhatArrives) {
  const proto::RunConfig config = Config("max_policy_lag: 2");
  service::FakeNetwork net;
  net.SetChunkFaults({/*drop=*/0.1, /*duplicate=*/0.1, /*corrupt=*/0.05, /*reorder=*/0.1, /*seed=*/4});
  ASSERT_TRUE(Serve(config, &net, "async", 90s).ok());
  const proto::Checkpoint c = Final("async");
  EXPECT_GE(c.counters().env_steps(), 768);
  for (float p : c.parameters()) ASSERT_TRUE(std::isfinite(p));
  EXPECT_LE(LastMetric("async", "lag_max"), 2);
}

}  // namespace
}  // namespace avdrl
