#include "evaluator/metrics.h"

#include <cmath>
#include <filesystem>

#include "common/util/files.h"
#include "gtest/gtest.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

using test::kInf;
using test::MakeStep;

// Five steps at 5 Hz with known TTCs, speeds and positions.
proto::EpisodeTrace KnownEpisode() {
  proto::EpisodeTrace ep;
  ep.set_episode(3);
  ep.set_seed(103);
  const double ttc[5] = {kInf, 5.0, 0.8, 0.5, -0.1};
  const int lane[5] = {1, 1, 0, 0, 0};
  for (int t = 0; t < 5; ++t) {
    *ep.add_steps() = MakeStep(t, 0.2, 10.0 + 6.0 * t, 30.0, lane[t], ttc[t], 0, 0.1 * (t + 1));
  }
  proto::EgoState* f = ep.mutable_final_ego();
  f->set_x_m(40.0);
  f->set_vx_mps(20.0);
  f->set_lane(0);
  f->set_crashed(true);
  f->set_on_road(true);
  return ep;
}

TEST(Metrics, HandBuiltEpisode) {
  const EpisodeMetrics m = ComputeEpisodeMetrics(KnownEpisode(), 3, 2);
  EXPECT_EQ(m.episode, 3);
  EXPECT_EQ(m.seed, 103u);
  EXPECT_EQ(m.length, 5);
  EXPECT_DOUBLE_EQ(m.ttc_below_1s_ratio, 3.0 / 5);  // 0.8, 0.5 and the overlap -0.1
  EXPECT_DOUBLE_EQ(m.min_ttc_s, -0.1);
  // Speeds after each step: steps 1..4 (30 m/s) then the final state (20 m/s).
  EXPECT_DOUBLE_EQ(m.mean_speed_mps, (4 * 30.0 + 20.0) / 5);
  EXPECT_DOUBLE_EQ(m.distance_m, 40.0 - 10.0);
  EXPECT_TRUE(m.crashed);
  EXPECT_FALSE(m.offroad);
  EXPECT_NEAR(m.episode_return, 0.1 + 0.2 + 0.3 + 0.4 + 0.5, 1e-12);
  EXPECT_EQ(m.lane_changes, 1);
}

TEST(Metrics, NoLeaderMeansInfiniteMinimumTtcAndTheCapApplies) {
  proto::EpisodeTrace ep;
  for (int t = 0; t < 3; ++t) *ep.add_steps() = MakeStep(t, 0.2, 5.0 * t, 25, 1, kInf, 0);
  ep.mutable_final_ego()->set_x_m(15);
  ep.mutable_final_ego()->set_vx_mps(25);
  ep.mutable_final_ego()->set_lane(1);
  ep.mutable_final_ego()->set_on_road(false);  // left the road on the last step
  const EpisodeMetrics m = ComputeEpisodeMetrics(ep, 3, 2);
  EXPECT_EQ(m.ttc_below_1s_ratio, 0.0);
  EXPECT_TRUE(std::isinf(m.min_ttc_s));
  EXPECT_TRUE(m.offroad);
  EXPECT_EQ(MetricValue(m, Metric::kMinTtc, 30.0), 30.0);
  EXPECT_EQ(MetricValue(m, Metric::kOffroadRate, 30.0), 1.0);
}

TEST(Metrics, EmptyEpisode) {
  const EpisodeMetrics m = ComputeEpisodeMetrics(proto::EpisodeTrace(), 3, 2);
  EXPECT_EQ(m.length, 0);
  EXPECT_EQ(m.lane_changes, 0);
}

TEST(Metrics, SummaryMatchesNaiveMeans) {
  std::vector<EpisodeMetrics> eps(4);
  const double speed[4] = {20, 22, 27, 31};
  const double min_ttc[4] = {0.5, 3, kInf, 50};
  for (int i = 0; i < 4; ++i) {
    eps[i].mean_speed_mps = speed[i];
    eps[i].min_ttc_s = min_ttc[i];
    eps[i].crashed = i == 1;
  }
  const Summary s = Summarise(eps, 30);
  EXPECT_EQ(s.episodes, 4);
  EXPECT_DOUBLE_EQ(s.metric[static_cast<int>(Metric::kMeanSpeed)].mean, 25.0);
  EXPECT_DOUBLE_EQ(s.metric[static_cast<int>(Metric::kMinTtc)].mean, (0.5 + 3 + 30 + 30) / 4);
  const MeanCi& crash = s.metric[static_cast<int>(Metric::kCrashRate)];
  EXPECT_DOUBLE_EQ(crash.mean, 0.25);
  EXPECT_GT(crash.lo, 0.0);  // Wilson, not a t interval around 0.25
  EXPECT_LT(crash.hi, 1.0);
  const std::string table = SummaryTable(s, "model");
  EXPECT_NE(table.find("average speed (m/s)"), std::string::npos);
  const std::string json = SummaryJson(s, proto::RunInfo());
  EXPECT_NE(json.find("\"mean_speed_mps\": {\"mean\": 25"), std::string::npos) << json;
}

TEST(Metrics, TtcRatioIntervalStaysInsideZeroOne) {
  // Three episodes never below 1 s, one 10% of the time: the t interval would be
  // 0.025 -+ 3.182446 * 0.025 = [-0.0546, 0.1046]; the logit-scale one (stats_test.cc, by hand) is
  // [1 / (1 + 39 e^(t / 0.975)), 1 / (1 + 39 e^(-t / 0.975))] = [0.000979, 0.4014].
  std::vector<EpisodeMetrics> eps(4);
  eps[3].ttc_below_1s_ratio = 0.1;
  const Summary s = Summarise(eps, 30);
  const MeanCi& r = s.metric[static_cast<int>(Metric::kTtcBelow1s)];
  EXPECT_DOUBLE_EQ(r.mean, 0.025);
  EXPECT_NEAR(r.lo, 0.0009793818012111956, 1e-12);
  EXPECT_NEAR(r.hi, 0.40142907531747285, 1e-9);
  EXPECT_GE(r.lo, 0.0);
  EXPECT_LE(r.hi, 1.0);
  // Every rate and ratio of the summary stays inside [0, 1]; the other means keep the t interval.
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    if (!IsRate(m) && !IsRatio(m)) continue;
    EXPECT_GE(s.metric[k].lo, 0.0) << MetricName(m);
    EXPECT_LE(s.metric[k].hi, 1.0) << MetricName(m);
  }
  EXPECT_TRUE(IsRatio(Metric::kTtcBelow1s));
  EXPECT_FALSE(IsRatio(Metric::kMeanSpeed));
  const std::string json = SummaryJson(s, proto::RunInfo());
  EXPECT_NE(json.find("\"ttc_below_1s_ratio\": {\"mean\": 0.025, \"sd\": 0.05"), std::string::npos) << json;
  EXPECT_NE(json.find("\"interval\": \"logit_t\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"mean_speed_mps\": {\"mean\": 0, \"sd\": 0, \"ci_low\": 0, \"ci_high\": 0, "
                      "\"n\": 4, \"interval\": \"t\"}"),
            std::string::npos)
      << json;
  EXPECT_NE(json.find("\"crash_rate\": {\"mean\": 0, \"sd\": 0, \"ci_low\": 0, "), std::string::npos) << json;
  EXPECT_NE(SummaryTable(s, "m").find("t on the logit scale for the TTC ratio"), std::string::npos);
}

TEST(Metrics, EpisodesCsvRoundTrip) {
  std::vector<EpisodeMetrics> eps;
  eps.push_back(ComputeEpisodeMetrics(KnownEpisode(), 3, 2));
  EpisodeMetrics inf;
  inf.episode = 1;
  inf.seed = 9;
  inf.min_ttc_s = kInf;
  eps.push_back(inf);
  const std::string dir = test::TempDir("csv");
  const std::string path = dir + "/episodes.csv";
  ASSERT_TRUE(WriteFileAtomic(path, EpisodesCsv(eps)).ok());
  absl::StatusOr<std::vector<EpisodeMetrics>> back = ReadEpisodesCsv(path);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->size(), 2u);
  EXPECT_EQ((*back)[0].seed, 103u);
  EXPECT_DOUBLE_EQ((*back)[0].min_ttc_s, -0.1);
  EXPECT_DOUBLE_EQ((*back)[0].mean_speed_mps, 28.0);
  EXPECT_TRUE((*back)[0].crashed);
  EXPECT_EQ((*back)[0].lane_changes, 1);
  EXPECT_TRUE(std::isinf((*back)[1].min_ttc_s));
}

TEST(Metrics, EpisodesCsvMissingColumnIsNamed) {
  const std::string path = test::TempDir("bad") + "/episodes.csv";
  ASSERT_TRUE(WriteFileAtomic(path, "episode,seed\n0,1\n").ok());
  absl::StatusOr<std::vector<EpisodeMetrics>> back = ReadEpisodesCsv(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("'length'"), std::string::npos) << back.status();
}

TEST(Metrics, JsonNumbersAreShortestAndNullForNonFinite) {
  EXPECT_EQ(JsonNumber(0.95), "0.95");
  EXPECT_EQ(JsonNumber(1.94), "1.94");
  EXPECT_EQ(JsonNumber(25), "25");
  EXPECT_EQ(JsonNumber(kInf), "null");
  EXPECT_EQ(JsonNumber(std::nan("")), "null");
  EXPECT_EQ(std::stod(JsonNumber(0.1 + 0.2)), 0.1 + 0.2);
  EXPECT_EQ(JsonString("a\"b\n"), "\"a\\\"b\\n\"");
}

TEST(Metrics, ReversalWindowSteps) {
  EXPECT_EQ(ReversalWindowSteps(2.0, 0.2), 10);
  EXPECT_EQ(ReversalWindowSteps(0.0, 0.2), 0);
  EXPECT_EQ(ReversalWindowSteps(1.0, 1.0), 1);
}

}  // namespace
}  // namespace avdrl::evaluator
