#include "evaluator/explain.h"
#include "evaluator/explain_report.h"

#include <cmath>
#include <filesystem>

#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"
#include "gtest/gtest.h"
#include "tests/evaluator/synthetic_trace.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

using test::kDt;
using test::kHeads;
using test::LeftLeaderDistance;
using test::LeftLeaderWeight;
using test::SyntheticEpisodes;

Explainer Analyse(ExplainOptions o = {}) {
  Explainer ex(test::MakeHeader(kHeads, kDt), o);
  for (const proto::EpisodeTrace& ep : SyntheticEpisodes()) ex.AddEpisode(ep);
  return ex;
}

TEST(Explain, DetectsAndClassifiesTheLaneChanges) {
  const Explainer ex = Analyse();
  ASSERT_EQ(ex.events().size(), 3u);
  EXPECT_EQ(ex.events()[0].episode, 0);
  EXPECT_EQ(ex.events()[0].change.step, 30);
  EXPECT_EQ(ex.events()[0].change.type, LaneChangeType::kLeftFromRight);
  EXPECT_DOUBLE_EQ(ex.events()[0].time_s, 6.0);
  EXPECT_EQ(ex.events()[1].change.type, LaneChangeType::kRightFromMiddle);
  EXPECT_EQ(ex.events()[2].change.type, LaneChangeType::kLeftFromRight);
  EXPECT_EQ(ex.events()[2].change.step, 25);
  EXPECT_EQ(ex.EventCount(LaneChangeType::kLeftFromRight), 2);
  EXPECT_EQ(ex.EventCount(LaneChangeType::kLeftFromMiddle), 0);
  EXPECT_EQ(ex.steps(), 60 + 40 + 20);
  const std::string csv = LaneChangesCsv(ex.events());
  EXPECT_NE(csv.find("\n0,0,50,30,6,2,1,0,1,0,30\n"), std::string::npos) << csv;
}

TEST(Explain, SpatialPointsAreTheTargetLeaderBeforeTheChange) {
  const Explainer ex = Analyse();
  const auto& left = ex.spatial_points(LaneChangeType::kLeftFromRight);
  // 30 steps of ep0 (10 s window = 50 steps, cut at the episode start); ep1's second change has
  // no left leader in its window.
  ASSERT_EQ(left.size(), 30u);
  for (const SpatialPoint& p : left) {
    EXPECT_EQ(p.episode, 0);
    EXPECT_LT(p.step, 30);
    EXPECT_NEAR(p.rel_time_s, (p.step - 30) * kDt, 1e-12);
    EXPECT_DOUBLE_EQ(p.distance_norm, LeftLeaderDistance(p.step) / 200);
    EXPECT_FLOAT_EQ(static_cast<float>(p.weight[1]), LeftLeaderWeight(p.step, 1));
  }
  EXPECT_NEAR(ex.SpatialCorrelation(LaneChangeType::kLeftFromRight, 0), -1.0, 1e-9);
  EXPECT_NEAR(ex.SpatialCorrelation(LaneChangeType::kLeftFromRight, 1), -1.0, 1e-9);
  const auto& right = ex.spatial_points(LaneChangeType::kRightFromMiddle);
  ASSERT_EQ(right.size(), 6u);  // steps 9..4, where the right leader is present
  EXPECT_EQ(right.front().step, 9);
  EXPECT_EQ(right.back().step, 4);
  EXPECT_TRUE(std::isnan(ex.SpatialCorrelation(LaneChangeType::kRightFromMiddle, 0)));  // constant weight
  EXPECT_TRUE(ex.spatial_points(LaneChangeType::kRightFromLeft).empty());
}

TEST(Explain, ShorterWindowCutsThePoints) {
  ExplainOptions o;
  o.spatial_window_s = 1.0;  // 5 steps
  EXPECT_EQ(Analyse(o).spatial_points(LaneChangeType::kLeftFromRight).size(), 5u);
}

TEST(Explain, HistogramMatchesANaiveLoop) {
  ExplainOptions o;
  o.distance_bins = 8;
  o.weight_bins = 5;
  const Explainer ex = Analyse(o);
  for (int h = 0; h < kHeads; ++h) {
    const Histogram2D hist = ex.SpatialHistogram(LaneChangeType::kLeftFromRight, h);
    std::vector<int> naive(8 * 5, 0);
    for (const SpatialPoint& p : ex.spatial_points(LaneChangeType::kLeftFromRight)) {
      int ix = -1, iy = -1;
      for (int i = 0; i < 8; ++i) {
        if (p.distance_norm >= i / 8.0 && (p.distance_norm < (i + 1) / 8.0 || i == 7)) ix = i;
      }
      for (int j = 0; j < 5; ++j) {
        if (p.weight[h] >= j / 5.0 && (p.weight[h] < (j + 1) / 5.0 || j == 4)) iy = j;
      }
      ASSERT_GE(ix, 0);
      ASSERT_GE(iy, 0);
      ++naive[ix * 5 + iy];
    }
    int total = 0;
    for (int i = 0; i < 8; ++i) {
      for (int j = 0; j < 5; ++j) {
        EXPECT_EQ(hist.count(i, j), naive[i * 5 + j]) << h << " " << i << " " << j;
        total += naive[i * 5 + j];
      }
    }
    EXPECT_EQ(total, 30);
    EXPECT_EQ(hist.total(), 30);
  }
}

TEST(Explain, TemporalExampleAndMeanAgainstNaive) {
  const Explainer ex = Analyse();
  // Default: the first lane change of each subtype that occurs.
  ASSERT_EQ(ex.examples().size(), 2u);
  const TemporalExample& e0 = ex.examples()[0];
  EXPECT_EQ(e0.event.episode, 0);
  ASSERT_EQ(e0.samples.size(), 50u + 25u + 1u);  // 10 s before, 5 s after, at 5 Hz
  const TemporalSample& at = e0.samples[50];      // the lane-change point itself
  EXPECT_EQ(at.offset, 0);
  EXPECT_TRUE(at.valid);
  EXPECT_TRUE(at.present[0]);                     // now the leader of its own lane
  EXPECT_FLOAT_EQ(static_cast<float>(at.weight[0][0]), 0.6f);
  const TemporalSample& before = e0.samples[50 - 5];
  EXPECT_TRUE(before.present[1]);                 // the left leader before the change
  EXPECT_FLOAT_EQ(static_cast<float>(before.weight[1][1]), LeftLeaderWeight(25, 1));
  EXPECT_FALSE(e0.samples[0].valid);              // 10 s before step 30 is before the episode

  // The mean over ep0@30 and ep1@25 at each offset, against a direct computation.
  const std::vector<proto::EpisodeTrace> eps = SyntheticEpisodes();
  const std::vector<TemporalMeanPoint> mean = ex.TemporalMean(LaneChangeType::kLeftFromRight);
  ASSERT_EQ(mean.size(), 76u);
  for (const TemporalMeanPoint& p : mean) {
    std::vector<double> w;  // head 0, left leader
    for (const auto& [ep, step] : {std::pair{0, 30}, std::pair{1, 25}}) {
      const int t = step + p.offset;
      if (t >= 0 && t < eps[ep].steps_size()) w.push_back(eps[ep].steps(t).attention(sim::kSlotLeftLeader));
    }
    ASSERT_EQ(p.n, static_cast<int>(w.size())) << p.offset;
    if (w.empty()) continue;
    double m = 0;
    for (double v : w) m += v;
    m /= w.size();
    EXPECT_NEAR(p.mean[0][1], m, 1e-12) << p.offset;
    if (w.size() == 2) {
      EXPECT_NEAR(p.sd[0][1], std::fabs(w[0] - w[1]) / std::sqrt(2.0), 1e-9);
    }
  }
}

TEST(Explain, ChosenLaneChangesAndMissingOnes) {
  ExplainOptions o;
  o.chosen = {{1, 25}, {2, 5}};
  const Explainer ex = Analyse(o);
  ASSERT_EQ(ex.examples().size(), 1u);
  EXPECT_EQ(ex.examples()[0].event.change.step, 25);
  ASSERT_EQ(ex.MissingChosen().size(), 1u);
  EXPECT_EQ(ex.MissingChosen()[0], std::make_pair(2, 5));
}

TEST(Explain, HeadSummariesShareSumsToOneAndTrackDistance) {
  const Explainer ex = Analyse();
  for (int h = 0; h < kHeads; ++h) {
    double total = 0;
    for (int j = 0; j < sim::kObsRows; ++j) total += ex.HeadSummary(h, j).share;
    EXPECT_NEAR(total, 1.0, 1e-6);
  }
  const HeadSlotSummary ll = ex.HeadSummary(0, sim::kSlotLeftLeader);
  EXPECT_EQ(ll.n_present, 30);
  EXPECT_NEAR(ll.presence_rate, 30.0 / 120, 1e-12);
  EXPECT_NEAR(ll.corr_distance, -1.0, 1e-9);
  double sum = 0;
  for (int t = 0; t < 30; ++t) sum += LeftLeaderWeight(t, 0);
  EXPECT_NEAR(ll.mean_when_present, sum / 30, 1e-6);
  EXPECT_NEAR(ll.share, sum / 120, 1e-6);
  EXPECT_TRUE(std::isnan(ex.HeadSummary(0, sim::kSlotLeftFollower).mean_when_present));
}

TEST(Explain, WritesCsvScriptsAndReport) {
  const Explainer ex = Analyse();
  const std::string dir = test::TempDir("out");
  FigureRenderer renderer("avdrl-no-such-gnuplot");  // figures as scripts only
  EXPECT_FALSE(renderer.available());
  HtmlReport report("test");
  ASSERT_TRUE(WriteExplainability(ex, dir, &renderer, &report, "").ok());
  for (const char* f : {"lane_changes.csv", "spatial_correlation.csv", "spatial_h1.gp", "spatial_h2.gp",
                        "spatial_points_left_right_to_middle.csv", "spatial_hist_left_right_to_middle_h1.csv",
                        "temporal_ep0_step30.csv", "temporal_ep0_step30.gp",
                        "temporal_mean_left_right_to_middle.csv", "head_summary.csv", "head_summary.gp"}) {
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir) / f)) << f;
  }
  const std::string html = report.Render();
  EXPECT_NE(html.find("was not rendered"), std::string::npos);
  EXPECT_NE(html.find("Head 1 gives the most attention"), std::string::npos);
}

TEST(Explain, BaselineHasOnlyLaneChanges) {
  Explainer ex(test::MakeHeader(0, kDt), ExplainOptions{});
  std::vector<int> lanes(21, 1);
  for (int t = 10; t < 21; ++t) lanes[t] = 0;
  proto::EpisodeTrace ep;
  for (int t = 0; t < 20; ++t) *ep.add_steps() = test::MakeStep(t, kDt, 6.0 * t, 30, lanes[t], 9.0, 0);
  ep.mutable_final_ego()->set_lane(0);
  ex.AddEpisode(ep);
  EXPECT_EQ(ex.events().size(), 1u);
  EXPECT_TRUE(ex.examples().empty());
  const std::string dir = test::TempDir("mlp");
  FigureRenderer renderer("avdrl-no-such-gnuplot");
  HtmlReport report("test");
  ASSERT_TRUE(WriteExplainability(ex, dir, &renderer, &report, "").ok());
  EXPECT_NE(report.Render().find("no attention weights"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::evaluator
