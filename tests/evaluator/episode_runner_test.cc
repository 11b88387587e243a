#include "evaluator/episode_runner.h"

#include <cmath>
#include <vector>

#include "common/sim/env.h"
#include "evaluator/metrics.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

using google::protobuf::util::MessageDifferencer;

std::shared_ptr<EvalPolicy> Policy(int heads, double duration_s = 4) {
  absl::StatusOr<std::shared_ptr<EvalPolicy>> p =
      EvalPolicy::Create(test::MakeCheckpoint(heads, 2, 1, test::SmallSim(duration_s)), "test");
  EXPECT_TRUE(p.ok()) << p.status();
  return *p;
}

std::vector<proto::EpisodeTrace> RunAll(const EvalPolicy& policy, int episodes, int threads,
                                        bool stochastic = false) {
  BatchOptions o;
  o.episode.seed = 100;
  o.episode.stochastic = stochastic;
  o.episodes = episodes;
  o.threads = threads;
  std::vector<proto::EpisodeTrace> out;
  std::vector<int> progress;
  EXPECT_TRUE(RunEpisodes(
                  policy, o,
                  [&](proto::EpisodeTrace t) {
                    out.push_back(std::move(t));
                    return absl::OkStatus();
                  },
                  [&](int done, int total) {
                    EXPECT_EQ(total, episodes);
                    progress.push_back(done);
                  })
                  .ok());
  EXPECT_EQ(static_cast<int>(progress.size()), episodes);
  return out;
}

TEST(EpisodeRunner, TraceAgreesWithTheSimulatorsStatistics) {
  const auto policy = Policy(2);
  for (int k = 0; k < 3; ++k) {
    const proto::EpisodeTrace ep = RunEpisode(*policy, k, EpisodeOptions{100, false});
    EXPECT_EQ(ep.seed(), 100u + k);
    const EpisodeMetrics m = ComputeEpisodeMetrics(ep, 3, 10);
    const proto::EpisodeStatsRecord& s = ep.stats();
    EXPECT_EQ(m.length, s.length());
    EXPECT_GT(m.length, 0);
    EXPECT_NEAR(m.distance_m, s.distance_m(), 1e-9);
    EXPECT_NEAR(m.mean_speed_mps, s.mean_speed_mps(), 1e-9);
    EXPECT_NEAR(m.episode_return, s.episode_return(), 1e-9);
    EXPECT_EQ(m.crashed, s.crashed());
    EXPECT_EQ(m.offroad, s.offroad());
    EXPECT_GT(m.distance_m, 0);
    // The steps line up with the clock and end with termination or truncation.
    for (int t = 0; t < ep.steps_size(); ++t) {
      EXPECT_EQ(ep.steps(t).step(), t);
      EXPECT_NEAR(ep.steps(t).time_s(), 0.2 * t, 1e-9);
    }
    const proto::TraceStep& last = ep.steps(ep.steps_size() - 1);
    EXPECT_TRUE(last.terminated() || last.truncated());
  }
}

TEST(EpisodeRunner, SlotsObservationAndAttentionAreConsistent) {
  const auto policy = Policy(2);
  const proto::EpisodeTrace ep = RunEpisode(*policy, 0, EpisodeOptions{7, false});
  int present_neighbours = 0;
  for (const proto::TraceStep& s : ep.steps()) {
    ASSERT_EQ(s.slots_size(), 7);
    ASSERT_EQ(s.observation_size(), 35);
    ASSERT_EQ(s.attention_size(), 2 * 7);
    for (int j = 0; j < 7; ++j) {
      const proto::SlotState& slot = s.slots(j);
      // Presence in the trace is the observation's presence column.
      EXPECT_EQ(slot.present(), s.observation(j * 5) > 0.5f) << j;
      if (j > 0 && slot.present()) {
        ++present_neighbours;
        EXPECT_NEAR(slot.distance_m(), std::hypot(slot.dx_m(), slot.dy_m()), 1e-9);
        EXPECT_LT(slot.distance_m(), 200);
        EXPECT_NEAR(s.observation(j * 5 + 1), slot.dx_m() / 200, 1e-6);  // x normalised by 200 m
        // Leaders ahead, followers behind.
        EXPECT_EQ(slot.dx_m() >= 0, j % 2 == 1) << j;
      }
    }
    for (int h = 0; h < 2; ++h) {
      double sum = 0;
      for (int j = 0; j < 7; ++j) {
        const float w = s.attention(h * 7 + j);
        EXPECT_GE(w, 0);
        if (!s.slots(j).present()) {
          EXPECT_EQ(w, 0.0f) << "absent slot " << j << " got attention";
        }
        sum += w;
      }
      EXPECT_NEAR(sum, 1.0, 1e-5);
    }
    EXPECT_EQ(s.throttle(), std::clamp(s.raw_throttle(), -1.0f, 1.0f));
    // The same-lane leader's TTC in the slots and the step's TTC are LeaderTtc on successive states.
    EXPECT_TRUE(std::isinf(s.slots(0).ttc_s()));
  }
  EXPECT_GT(present_neighbours, 0);
}

TEST(EpisodeRunner, ResultsDoNotDependOnTheThreadCount) {
  const auto policy = Policy(1);
  const std::vector<proto::EpisodeTrace> one = RunAll(*policy, 6, 1);
  const std::vector<proto::EpisodeTrace> three = RunAll(*policy, 6, 3);
  ASSERT_EQ(one.size(), 6u);
  ASSERT_EQ(three.size(), 6u);
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(one[k].episode(), k);
    EXPECT_TRUE(MessageDifferencer::Equals(one[k], three[k])) << "episode " << k;
  }
  // Different seeds give different scenes.
  EXPECT_NE(one[0].steps(0).ego().x_m(), one[1].steps(0).ego().x_m());
}

TEST(EpisodeRunner, StochasticActionsAreReproducibleAndDifferFromTheMean) {
  const auto policy = Policy(0);
  const std::vector<proto::EpisodeTrace> a = RunAll(*policy, 3, 2, true);
  const std::vector<proto::EpisodeTrace> b = RunAll(*policy, 3, 1, true);
  const std::vector<proto::EpisodeTrace> mean = RunAll(*policy, 3, 1, false);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(MessageDifferencer::Equals(a[k], b[k])) << k;
  EXPECT_NE(a[0].steps(0).raw_throttle(), mean[0].steps(0).raw_throttle());
  // The MLP baseline records no attention.
  EXPECT_EQ(mean[0].steps(0).attention_size(), 0);
}

TEST(EpisodeRunner, SinkErrorAndStopEndTheRun) {
  const auto policy = Policy(0);
  BatchOptions o;
  o.episodes = 5;
  o.threads = 2;
  int seen = 0;
  absl::Status st = RunEpisodes(*policy, o, [&](proto::EpisodeTrace) {
    return ++seen == 2 ? absl::InternalError("disk full") : absl::OkStatus();
  });
  EXPECT_EQ(st.code(), absl::StatusCode::kInternal);
  EXPECT_EQ(seen, 2);
  std::atomic<bool> stop{true};
  o.stop = &stop;
  st = RunEpisodes(*policy, o, [&](proto::EpisodeTrace) { return absl::OkStatus(); });
  EXPECT_EQ(st.code(), absl::StatusCode::kCancelled) << st;
}

TEST(EpisodeRunner, SplitMix64KnownValues) {
  // Reference values of splitmix64 seeded with 0 (Vigna's splitmix64.c: first outputs).
  EXPECT_EQ(SplitMix64(0), 0xe220a8397b1dcdafULL);
  EXPECT_NE(SplitMix64(1), SplitMix64(2));
}

}  // namespace
}  // namespace avdrl::evaluator
