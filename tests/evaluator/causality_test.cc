// The causal analysis of attention traces: which samples enter each analysis, the correlation
// against a naive loop, known spatial and temporal structures recovered from synthetic traces,
// left-out slots, too few samples, and the files and report.
#include "evaluator/causality.h"
#include "evaluator/causality_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/causal/pag_format.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "evaluator/gnuplot.h"
#include "gtest/gtest.h"
#include "tests/evaluator/causal_synthetic.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;
using test::SlotWeights;

constexpr int kHeads = 2;
// The structure tests use a small alpha: TS-ICD tests about 120 pairs of truly independent
// variables, and at alpha = 0.01 one of them would come out dependent by chance about as often as
// not; the true dependencies (coefficients 0.7-0.9, n = 1000) have p-values of 0.
constexpr double kStructureAlpha = 1e-4;

std::vector<std::string> Lines(const std::string& text) {
  return absl::StrSplit(text, '\n', absl::SkipEmpty());
}

CausalCollector MakeCollector(const proto::TraceHeader& header, const CausalTraceOptions& o) {
  absl::StatusOr<CausalCollector> c = CausalCollector::Create(header, o);
  EXPECT_TRUE(c.ok()) << c.status();
  return *std::move(c);
}

TEST(CausalCollector, SamplesAreTheStepsOfThePaper) {
  // dt 0.2 s: 10 s = 50 steps, 5 s = 25 steps. Right (2) -> middle (1) at step 30 of 60; the ego
  // was in the right lane for only 30 steps, so the spatial window has 30 samples.
  std::vector<int> lanes(61, 1);
  for (int t = 0; t < 30; ++t) lanes[t] = 2;
  proto::EpisodeTrace ep = test::LaneEpisode(3, lanes, kHeads, 0.2);
  std::mt19937_64 rng(1);
  for (int t = 0; t < 60; ++t) {
    test::SetAttention(&ep, t, 0, test::Noise(&rng));
    test::SetAttention(&ep, t, 1, test::Noise(&rng));
  }
  CausalTraceOptions o;
  o.head = 2;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  EXPECT_EQ(c.spatial_window_steps(), 50);
  EXPECT_EQ(c.temporal_step_steps(), 25);
  c.AddEpisode(ep);
  const LaneChangeType type = LaneChangeType::kLeftFromRight;
  EXPECT_EQ(c.LaneChanges(type), 1);
  ASSERT_EQ(c.spatial(type).size(), 30u);
  for (int t = 0; t < 30; ++t) {
    const CausalSpatialSample& s = c.spatial(type)[t];
    EXPECT_EQ(s.step, t);
    EXPECT_EQ(s.episode, 3);
    EXPECT_EQ(s.event, 0);
    EXPECT_DOUBLE_EQ(s.rel_time_s, (t - 30) * 0.2);
    EXPECT_EQ(s.weight, test::AttentionAt(ep, t, 1)) << t;  // head 2
  }
  ASSERT_EQ(c.temporal(type).size(), 1u);
  const CausalTemporalSample& s = c.temporal(type)[0];
  EXPECT_EQ(s.step, 30);
  EXPECT_EQ(s.weight[0], test::AttentionAt(ep, 55, 1));  // t: 5 s after the point
  EXPECT_EQ(s.weight[1], test::AttentionAt(ep, 30, 1));  // t-1: the point
  EXPECT_EQ(s.weight[2], test::AttentionAt(ep, 5, 1));   // t-2: 5 s before
  for (LaneChangeType other : {LaneChangeType::kLeftFromMiddle, LaneChangeType::kRightFromLeft,
                               LaneChangeType::kRightFromMiddle}) {
    EXPECT_EQ(c.LaneChanges(other), 0);
    EXPECT_TRUE(c.spatial(other).empty());
  }
}

TEST(CausalCollector, TemporalNeedsBothNeighboursInsideTheEpisode) {
  // Middle -> left at step 3 (t-2 would be before the start), and left -> middle at step 8 of 10
  // (t after the end): both count as lane changes and have spatial samples, neither a temporal one.
  std::vector<int> lanes(11, 1);
  for (int t = 3; t < 8; ++t) lanes[t] = 0;
  CausalTraceOptions o;
  o.temporal_step_s = 1;      // 5 steps at 0.2 s
  o.reversal_window_s = 0.4;  // 2 steps: the change back 5 steps later is not a reversal
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  c.AddEpisode(test::LaneEpisode(0, lanes, kHeads, 0.2));
  EXPECT_EQ(c.LaneChanges(LaneChangeType::kLeftFromMiddle), 1);
  EXPECT_EQ(c.LaneChanges(LaneChangeType::kRightFromLeft), 1);
  EXPECT_EQ(c.spatial(LaneChangeType::kLeftFromMiddle).size(), 3u);
  EXPECT_EQ(c.spatial(LaneChangeType::kRightFromLeft).size(), 5u);
  EXPECT_EQ(c.TemporalOutside(LaneChangeType::kLeftFromMiddle), 1);
  EXPECT_EQ(c.TemporalOutside(LaneChangeType::kRightFromLeft), 1);
  EXPECT_TRUE(c.temporal(LaneChangeType::kLeftFromMiddle).empty());
}

TEST(CausalCollector, RejectsBadOptions) {
  CausalTraceOptions o;
  absl::StatusOr<CausalCollector> c = CausalCollector::Create(test::MakeHeader(0), o);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(c.status().message().find("no attention weights"), std::string::npos) << c.status();
  o.head = 3;
  c = CausalCollector::Create(test::MakeHeader(2), o);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("--head 3 is not a head of this model (heads 1..2)"),
            std::string::npos) << c.status();
  o.head = 0;
  EXPECT_EQ(CausalCollector::Create(test::MakeHeader(2), o).status().code(),
            absl::StatusCode::kInvalidArgument);
  o = CausalTraceOptions();
  o.alpha = 1;
  c = CausalCollector::Create(test::MakeHeader(2), o);
  EXPECT_NE(c.status().message().find("--alpha must be in (0, 1)"), std::string::npos) << c.status();
  o = CausalTraceOptions();
  o.spatial_window_s = 0.05;  // a quarter of a step
  c = CausalCollector::Create(test::MakeHeader(2, 0.2), o);
  EXPECT_NE(c.status().message().find("--spatial-window-s 0.05 is shorter than one policy step"),
            std::string::npos) << c.status();
  o = CausalTraceOptions();
  o.temporal_step_s = -5;
  c = CausalCollector::Create(test::MakeHeader(2, 0.2), o);
  EXPECT_NE(c.status().message().find("--temporal-step-s -5"), std::string::npos) << c.status();
  o = CausalTraceOptions();
  o.reversal_window_s = std::nan("");
  EXPECT_EQ(CausalCollector::Create(test::MakeHeader(2, 0.2), o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Spatial structure: before each left change from the right lane, head 1's weights follow
// left_leader -> ego <- left_follower, ego -> leader (a Y-structure), the follower is independent
// noise, and the right slots get no attention (there is no right lane). 20 lane changes x 50
// steps = 1000 samples.
std::vector<proto::EpisodeTrace> YStructureEpisodes(int episodes, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<proto::EpisodeTrace> out;
  for (int k = 0; k < episodes; ++k) {
    std::vector<int> lanes(81, 1);
    for (int t = 0; t < 50; ++t) lanes[t] = 2;
    proto::EpisodeTrace ep = test::LaneEpisode(k, lanes, kHeads, 0.2);
    for (int t = 0; t < 80; ++t) {
      SlotWeights e = test::Noise(&rng);
      SlotWeights w{};
      w[sim::kSlotLeftLeader] = e[sim::kSlotLeftLeader];
      w[sim::kSlotLeftFollower] = e[sim::kSlotLeftFollower];
      w[sim::kSlotEgo] = 0.8 * w[sim::kSlotLeftLeader] + 0.8 * w[sim::kSlotLeftFollower] + e[sim::kSlotEgo];
      w[sim::kSlotLeader] = 0.9 * w[sim::kSlotEgo] + e[sim::kSlotLeader];
      w[sim::kSlotFollower] = e[sim::kSlotFollower];
      test::SetAttention(&ep, t, 0, w);
      test::SetAttention(&ep, t, 1, test::Noise(&rng));  // head 2: unrelated
    }
    out.push_back(std::move(ep));
  }
  return out;
}

TEST(CausalAnalysis, SpatialYStructure) {
  CausalTraceOptions o;
  o.alpha = kStructureAlpha;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  const std::vector<proto::EpisodeTrace> episodes = YStructureEpisodes(20, 7);
  for (const proto::EpisodeTrace& ep : episodes) c.AddEpisode(ep);
  const SubtypeCausality r = AnalyzeSpatialCausality(c, LaneChangeType::kLeftFromRight);
  ASSERT_EQ(r.outcome, CausalOutcome::kOk) << r.message;
  EXPECT_EQ(r.lane_changes, 20);
  EXPECT_EQ(r.samples, 1000);
  EXPECT_EQ(r.slots, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(r.excluded_slots, (std::vector<int>{sim::kSlotRightLeader, sim::kSlotRightFollower}));
  EXPECT_EQ(r.analysis->names,
            (std::vector<std::string>{"ego", "leader", "follower", "left_leader", "left_follower"}));
  EXPECT_EQ(r.analysis->algorithm, "icd");
  EXPECT_EQ(r.analysis->num_samples, 1000);
  EXPECT_EQ(CausalEdgeLines(r), (std::vector<std::string>{"ego --> leader", "ego <-o left_leader",
                                                          "ego <-o left_follower"}));

  // The correlation is CLEANN's K = A A^T over the stored weights, against a naive loop.
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(5, 5);
  for (const proto::EpisodeTrace& ep : episodes) {
    for (int t = 0; t < 50; ++t) {
      const SlotWeights w = test::AttentionAt(ep, t, 0);
      for (int i = 0; i < 5; ++i) {
        for (int j = 0; j < 5; ++j) k(i, j) += w[i] * w[j];
      }
    }
  }
  ASSERT_EQ(r.correlation.rows(), 5);
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j) {
      EXPECT_NEAR(r.correlation(i, j), k(i, j) / std::sqrt(k(i, i) * k(j, j)), 1e-12) << i << " " << j;
    }
  }
  // Nothing else in the trace.
  EXPECT_EQ(AnalyzeSpatialCausality(c, LaneChangeType::kRightFromMiddle).outcome,
            CausalOutcome::kNoLaneChanges);
}

TEST(CausalAnalysis, PearsonOptionCentresTheSamples) {
  // Offsets on the follower's and the left leader's weights: Pearson does not see them (the
  // Y-structure stays), the uncentred K = A A^T is dominated by them (the two look dependent).
  std::vector<proto::EpisodeTrace> episodes = YStructureEpisodes(20, 7);
  for (proto::EpisodeTrace& ep : episodes) {
    for (int t = 0; t < 50; ++t) {
      SlotWeights w = test::AttentionAt(ep, t, 0);
      w[sim::kSlotFollower] += 3.0;
      w[sim::kSlotLeftLeader] += 3.0;
      test::SetAttention(&ep, t, 0, w);
    }
  }
  CausalTraceOptions o;
  o.alpha = kStructureAlpha;
  o.correlation = CausalCorrelation::kPearson;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  for (const proto::EpisodeTrace& ep : episodes) c.AddEpisode(ep);
  const SubtypeCausality r = AnalyzeSpatialCausality(c, LaneChangeType::kLeftFromRight);
  ASSERT_EQ(r.outcome, CausalOutcome::kOk) << r.message;
  // The right slots are constant (0): left out as well.
  EXPECT_EQ(r.excluded_slots, (std::vector<int>{sim::kSlotRightLeader, sim::kSlotRightFollower}));
  EXPECT_EQ(CausalEdgeLines(r), (std::vector<std::string>{"ego --> leader", "ego <-o left_leader",
                                                          "ego <-o left_follower"}));
  // Pearson's r against a naive two-pass computation.
  std::vector<double> f, l;
  for (const proto::EpisodeTrace& ep : episodes) {
    for (int t = 0; t < 50; ++t) {
      f.push_back(test::AttentionAt(ep, t, 0)[sim::kSlotFollower]);
      l.push_back(test::AttentionAt(ep, t, 0)[sim::kSlotLeftLeader]);
    }
  }
  double mf = 0, ml = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    mf += f[i] / f.size();
    ml += l[i] / l.size();
  }
  double sfl = 0, sff = 0, sll = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    sfl += (f[i] - mf) * (l[i] - ml);
    sff += (f[i] - mf) * (f[i] - mf);
    sll += (l[i] - ml) * (l[i] - ml);
  }
  const int follower = 2, left_leader = 3;  // node ids (slots 0-4 analysed)
  EXPECT_NEAR(r.correlation(follower, left_leader), sfl / std::sqrt(sff * sll), 1e-12);
  EXPECT_LT(std::fabs(r.correlation(follower, left_leader)), 0.1);

  CausalTraceOptions uncentred = o;
  uncentred.correlation = CausalCorrelation::kAttention;
  CausalCollector u = MakeCollector(test::MakeHeader(kHeads, 0.2), uncentred);
  for (const proto::EpisodeTrace& ep : episodes) u.AddEpisode(ep);
  const SubtypeCausality ru = AnalyzeSpatialCausality(u, LaneChangeType::kLeftFromRight);
  ASSERT_EQ(ru.outcome, CausalOutcome::kOk) << ru.message;
  EXPECT_GT(ru.correlation(follower, left_leader), 0.8);
  const std::vector<std::string> edges = CausalEdgeLines(ru);
  EXPECT_TRUE(std::any_of(edges.begin(), edges.end(), [](const std::string& e) {
    return e.rfind("follower ", 0) == 0 && e.find(" left_leader") != std::string::npos;
  })) << absl::StrJoin(edges, "; ");
}

// Temporal structure, one episode per 100 lane changes alternating between a left change from the
// right lane (at steps 12, 36, ...) and a right change back (24, 48, ...), dt = 1 s so that t-2,
// t-1, t are 5 steps apart. Around every left change the ego's weight at one time point is driven
// by the left leader's and left follower's at the previous one; around the right changes every
// weight is independent noise.
std::vector<proto::EpisodeTrace> LaggedEpisodes(int episodes, uint64_t seed) {
  constexpr int kChanges = 100, kStint = 12, kLag = 5;
  std::mt19937_64 rng(seed);
  std::vector<proto::EpisodeTrace> out;
  for (int k = 0; k < episodes; ++k) {
    const int T = kStint * (kChanges + 1);
    std::vector<int> lanes(T + 1);
    for (int t = 0; t <= T; ++t) lanes[t] = (t / kStint) % 2 == 0 ? 2 : 1;
    proto::EpisodeTrace ep = test::LaneEpisode(k, lanes, kHeads, 1.0);
    for (int p = kStint; p < T; p += kStint) {
      const bool left = lanes[p] == 1;
      SlotWeights prev = test::Noise(&rng);
      test::SetAttention(&ep, p - kLag, 0, prev);
      for (int t : {p, p + kLag}) {
        SlotWeights w = test::Noise(&rng);
        if (left) {
          w[sim::kSlotEgo] += 0.7 * prev[sim::kSlotLeftLeader] + 0.7 * prev[sim::kSlotLeftFollower];
        }
        test::SetAttention(&ep, t, 0, w);
        prev = w;
      }
    }
    out.push_back(std::move(ep));
  }
  return out;
}

TEST(CausalAnalysis, TemporalLaggedInfluence) {
  CausalTraceOptions o;
  o.alpha = kStructureAlpha;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 1.0), o);
  for (const proto::EpisodeTrace& ep : LaggedEpisodes(20, 3)) c.AddEpisode(ep);
  const SubtypeCausality r = AnalyzeTemporalCausality(c, LaneChangeType::kLeftFromRight);
  ASSERT_EQ(r.outcome, CausalOutcome::kOk) << r.message;
  // 51 per episode: the last sample of each episode is one more left change, with no t.
  EXPECT_EQ(r.lane_changes, 1020);
  EXPECT_EQ(c.TemporalOutside(LaneChangeType::kLeftFromRight), 20);
  EXPECT_EQ(r.samples, 1000);
  EXPECT_TRUE(r.excluded_slots.empty());
  EXPECT_EQ(r.analysis->algorithm, "ts-icd");
  EXPECT_EQ(r.analysis->window, 3);
  ASSERT_EQ(r.analysis->names.size(), 21u);
  EXPECT_EQ(r.analysis->names[0], "ego_t");
  EXPECT_EQ(r.analysis->names[7], "ego_t-1");
  EXPECT_EQ(r.analysis->names[20], "right_follower_t-2");
  EXPECT_EQ(CausalEdgeLines(r),
            (std::vector<std::string>{"ego_t <-o left_leader_t-1", "ego_t <-o left_follower_t-1",
                                      "ego_t-1 <-o left_leader_t-2", "ego_t-1 <-o left_follower_t-2"}));
  const SubtypeCausality noise = AnalyzeTemporalCausality(c, LaneChangeType::kRightFromMiddle);
  ASSERT_EQ(noise.outcome, CausalOutcome::kOk) << noise.message;
  EXPECT_EQ(noise.samples, 1000);  // the last change of each episode has t at step T - 7
  EXPECT_TRUE(CausalEdgeLines(noise).empty());
}

TEST(CausalAnalysis, TooFewSamples) {
  CausalTraceOptions o;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  // 12 left changes from the right lane: 600 spatial samples, but only 12 temporal ones for 15
  // nodes (the right slots get no attention; 17 needed).
  for (const proto::EpisodeTrace& ep : YStructureEpisodes(12, 7)) c.AddEpisode(ep);
  // One right change from the middle lane with 4 steps before it: 4 spatial samples.
  std::vector<int> lanes(10, 2);
  for (int t = 0; t < 4; ++t) lanes[t] = 1;
  proto::EpisodeTrace short_ep = test::LaneEpisode(20, lanes, kHeads, 0.2);
  std::mt19937_64 rng(2);
  for (int t = 0; t < 9; ++t) test::SetAttention(&short_ep, t, 0, test::Noise(&rng));
  c.AddEpisode(short_ep);

  const SubtypeCausality t = AnalyzeTemporalCausality(c, LaneChangeType::kLeftFromRight);
  EXPECT_EQ(t.outcome, CausalOutcome::kTooFewSamples);
  EXPECT_EQ(t.samples, 12);
  EXPECT_EQ(t.min_samples, 17);
  EXPECT_EQ(t.excluded_slots, (std::vector<int>{sim::kSlotRightLeader, sim::kSlotRightFollower}));
  EXPECT_EQ(t.message,
            "too few samples: 12 lane changes with t-2 and t inside their episode (of 12); 15 nodes "
            "need at least 17 so that every CI test has n - |Z| - 3 >= 1");
  EXPECT_FALSE(t.analysis.has_value());
  const SubtypeCausality s = AnalyzeSpatialCausality(c, LaneChangeType::kRightFromMiddle);
  EXPECT_EQ(s.outcome, CausalOutcome::kTooFewSamples);
  EXPECT_EQ(s.samples, 4);
  EXPECT_EQ(s.message,
            "too few samples: 4 steps from 1 lane changes; 7 nodes need at least 9 so that every CI "
            "test has n - |Z| - 3 >= 1");
  // The short episode's change has no t-2 and no t.
  const SubtypeCausality none = AnalyzeTemporalCausality(c, LaneChangeType::kRightFromMiddle);
  EXPECT_EQ(none.outcome, CausalOutcome::kTooFewSamples);
  EXPECT_EQ(none.message, "no samples (0 lane changes with t-2 and t inside their episode (of 1))");
  const SubtypeCausality empty = AnalyzeSpatialCausality(c, LaneChangeType::kLeftFromMiddle);
  EXPECT_EQ(empty.outcome, CausalOutcome::kNoLaneChanges);
  EXPECT_EQ(empty.message, "no lane change of this subtype in the trace");
}

TEST(CausalAnalysis, NoAttentionAtAll) {
  // A lane change whose window has all the weight on... nothing (all weights 0).
  std::vector<int> lanes(40, 1);
  for (int t = 0; t < 20; ++t) lanes[t] = 2;
  proto::EpisodeTrace ep = test::LaneEpisode(0, lanes, kHeads, 0.2);
  for (int t = 0; t < 39; ++t) test::SetAttention(&ep, t, 0, SlotWeights{});
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), CausalTraceOptions());
  c.AddEpisode(ep);
  const SubtypeCausality r = AnalyzeSpatialCausality(c, LaneChangeType::kLeftFromRight);
  EXPECT_EQ(r.outcome, CausalOutcome::kTooFewSamples);
  EXPECT_EQ(r.excluded_slots.size(), 7u);
  EXPECT_EQ(r.message, "no slot received attention in the 20 steps from 1 lane changes");
}

TEST(CausalAnalysis, OneSlotWithAttentionIsTooFewForAGraph) {
  // All the weight on the leader at every step: one node, nothing to test.
  std::vector<int> lanes(40, 1);
  for (int t = 0; t < 20; ++t) lanes[t] = 2;
  proto::EpisodeTrace ep = test::LaneEpisode(0, lanes, kHeads, 0.2);
  SlotWeights w{};
  w[sim::kSlotLeader] = 1.0;
  for (int t = 0; t < 39; ++t) test::SetAttention(&ep, t, 0, w);
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), CausalTraceOptions());
  c.AddEpisode(ep);
  const SubtypeCausality r = AnalyzeSpatialCausality(c, LaneChangeType::kLeftFromRight);
  EXPECT_EQ(r.outcome, CausalOutcome::kTooFewSamples);
  EXPECT_EQ(r.slots, (std::vector<int>{sim::kSlotLeader}));
  EXPECT_EQ(r.message, "only one slot (leader) received attention in the 20 steps from 1 lane changes; "
                       "a graph needs two");
}

bool HaveGraphviz() {
  std::string output;
  return RunProcess({"dot", "-V"}, "", std::chrono::seconds(10), &output).ok();
}

TEST(CausalReport, WritesFilesSummaryAndReport) {
  CausalTraceOptions o;
  o.alpha = kStructureAlpha;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  for (const proto::EpisodeTrace& ep : YStructureEpisodes(12, 7)) c.AddEpisode(ep);
  const std::vector<SubtypeCausality> results = AnalyzeCausality(c);
  ASSERT_EQ(results.size(), 8u);
  const std::string dir = test::TempDir("causal");
  HtmlReport report("causality");
  ASSERT_TRUE(WriteCausality(c, results, dir, "dot", &report, "sub/").ok());
  const fs::path spatial = fs::path(dir) / "spatial_left_right_to_middle";
  for (const char* f : {"pag.csv", "pag.txt", "pag.dot", "tests.json", "samples.csv", "correlation.csv"}) {
    EXPECT_TRUE(fs::exists(spatial / f)) << f;
  }
  if (HaveGraphviz()) {
    EXPECT_TRUE(fs::exists(spatial / "pag.svg"));
    EXPECT_TRUE(fs::exists(spatial / "pag.png"));
  }
  absl::StatusOr<std::string> txt = ReadFile((spatial / "pag.txt").string());
  ASSERT_TRUE(txt.ok());
  EXPECT_EQ(*txt, "ego --> leader\nego <-o left_leader\nego <-o left_follower\n");
  // samples.csv: a header and the 600 steps with the 7 weights.
  absl::StatusOr<CsvTable> samples = ReadNumericCsv((spatial / "samples.csv").string(), true);
  ASSERT_TRUE(samples.ok()) << samples.status();
  EXPECT_EQ(samples->header.size(), 11u);
  EXPECT_EQ(samples->rows.size(), 600u);
  // Temporal: too few, so only its samples.
  const fs::path temporal = fs::path(dir) / "temporal_left_right_to_middle";
  EXPECT_TRUE(fs::exists(temporal / "samples.csv"));
  EXPECT_FALSE(fs::exists(temporal / "pag.csv"));
  EXPECT_FALSE(fs::exists(fs::path(dir) / "spatial_left_middle_to_left"));

  absl::StatusOr<std::string> summary = ReadFile(dir + "/causal_summary.csv");
  ASSERT_TRUE(summary.ok());
  const std::vector<std::string> rows = Lines(*summary);
  ASSERT_EQ(rows.size(), 9u);
  EXPECT_EQ(rows[0],
            "analysis,type,type_name,outcome,lane_changes,samples,min_samples,nodes,excluded_slots,"
            "edges,ci_tests,pag,message");
  EXPECT_EQ(rows[1].rfind(
                "spatial,0,left_right_to_middle,ok,12,600,7,5,right_leader right_follower,3,", 0),
            0u)
      << rows[1];
  EXPECT_NE(rows[1].find(",\"ego --> leader; ego <-o left_leader; ego <-o left_follower\",\"\""),
            std::string::npos) << rows[1];
  EXPECT_EQ(rows[2],
            "spatial,1,left_middle_to_left,no_lane_changes,0,0,0,0,,0,0,\"\","
            "\"no lane change of this subtype in the trace\"");
  EXPECT_EQ(rows[5].rfind("temporal,0,left_right_to_middle,too_few_samples,12,12,17,15,"
                          "right_leader right_follower,0,0,",
                          0),
            0u)
      << rows[5];
  absl::StatusOr<std::string> edges = ReadFile(dir + "/causal_edges.csv");
  ASSERT_TRUE(edges.ok());
  EXPECT_EQ(*edges,
            "analysis,type_name,from,edge,to\n"
            "spatial,left_right_to_middle,ego,-->,leader\n"
            "spatial,left_right_to_middle,ego,<-o,left_leader\n"
            "spatial,left_right_to_middle,ego,<-o,left_follower\n");

  const std::string html = report.Render();
  EXPECT_NE(html.find("<h2>Causality</h2>"), std::string::npos);
  EXPECT_NE(html.find("Spatial causality (Figure 9)"), std::string::npos);
  EXPECT_NE(html.find("Temporal causality (Figure 10)"), std::string::npos);
  EXPECT_NE(html.find("ego --&gt; leader; ego &lt;-o left_leader; ego &lt;-o left_follower"),
            std::string::npos);
  EXPECT_NE(html.find("too few samples: 12 lane changes"), std::string::npos);
  EXPECT_NE(html.find("no lane change of this subtype in the trace"), std::string::npos);
  EXPECT_NE(html.find("href=\"sub/spatial_left_right_to_middle/pag.csv\""), std::string::npos);
  EXPECT_NE(html.find("href=\"sub/causal_summary.csv\""), std::string::npos);
}

TEST(CausalReport, WithoutGraphvizTheGraphsStayDotFiles) {
  CausalTraceOptions o;
  o.alpha = kStructureAlpha;
  CausalCollector c = MakeCollector(test::MakeHeader(kHeads, 0.2), o);
  for (const proto::EpisodeTrace& ep : YStructureEpisodes(20, 7)) c.AddEpisode(ep);
  const std::string dir = test::TempDir("nodot");
  HtmlReport report("causality");
  ASSERT_TRUE(WriteCausality(c, AnalyzeCausality(c), dir, "avdrl-no-such-dot", &report, "").ok());
  const fs::path spatial = fs::path(dir) / "spatial_left_right_to_middle";
  EXPECT_TRUE(fs::exists(spatial / "pag.dot"));
  EXPECT_TRUE(fs::exists(spatial / "pag.csv"));
  EXPECT_FALSE(fs::exists(spatial / "pag.svg"));
  EXPECT_NE(report.Render().find("The graph was not rendered"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::evaluator
