// Per-episode driving metrics computed from an episode's trace (the paper's section IV-A, Fig. 6)
// and their summaries with 95% confidence intervals; episodes.csv and summary.json.
//
// From an EpisodeTrace with T steps (steps[t].ego: the state before action t; final_ego: after
// the last action):
//  * ttc_below_1s_ratio: the fraction of the T steps whose TTC to the same-lane leader after the
//    step (TraceStep.ttc_s) is below kTtcThresholdS (a negative TTC, an overlap, counts);
//  * min_ttc_s: the smallest of those TTCs, +inf when no leader was ever closing in. Summaries and
//    box plots use min(min_ttc_s, ttc_cap_s) so that the mean exists (the cap is recorded);
//  * mean_speed_mps: the mean forward speed (vx) after each step (= sim::EpisodeStats);
//  * distance_m: final_ego.x - steps[0].ego.x (= sim::EpisodeStats);
//  * crashed / offroad: any state after a step crashed / off the road;
//  * episode_return: the sum of the rewards; length: T;
//  * lane_changes: DetectLaneChanges on the lanes of steps[0..T-1].ego then final_ego.
#ifndef AVDRL_EVALUATOR_METRICS_H_
#define AVDRL_EVALUATOR_METRICS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "evaluator/lane_change.h"
#include "evaluator/stats.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

// The paper's unsafe-situation threshold (section IV-A): at 35 m/s with 100 ms reaction time and
// 10 m/s^2 braking a car needs about 3 s to stop, so TTC < 1 s is counted as unsafe.
inline constexpr double kTtcThresholdS = 1.0;
// Default cap on the minimum TTC in summaries and plots (s); beyond it nothing is at risk.
inline constexpr double kDefaultTtcCapS = 30.0;

struct EpisodeMetrics {
  int episode = 0;
  uint64_t seed = 0;
  int length = 0;
  double ttc_below_1s_ratio = 0;
  double min_ttc_s = 0;
  double mean_speed_mps = 0;
  double distance_m = 0;
  bool crashed = false;
  bool offroad = false;
  double episode_return = 0;
  int lane_changes = 0;
};

// The lane index at samples 0..T (see lane_change.h). Empty for an episode without steps.
std::vector<int> LaneSequence(const proto::EpisodeTrace& episode);

// REQUIRES: lanes_count >= 1 and every lane in the trace within [0, lanes_count).
EpisodeMetrics ComputeEpisodeMetrics(const proto::EpisodeTrace& episode, int lanes_count,
                                     int reversal_window_steps);

// The reversal window in samples for a policy period: round(window_s / policy_dt_s).
int ReversalWindowSteps(double reversal_window_s, double policy_dt_s);

// The metrics the summary, the curve and the comparison report, in their order.
enum class Metric : int {
  kTtcBelow1s = 0,
  kMinTtc = 1,
  kMeanSpeed = 2,
  kDistance = 3,
  kReturn = 4,
  kLength = 5,
  kLaneChanges = 6,
  kCrashRate = 7,
  kOffroadRate = 8,
};
inline constexpr int kNumMetrics = 9;
inline constexpr Metric kFigure6Metrics[4] = {Metric::kTtcBelow1s, Metric::kMinTtc,
                                             Metric::kMeanSpeed, Metric::kDistance};
const char* MetricName(Metric m);   // a column-safe identifier, e.g. "min_ttc_s"
const char* MetricTitle(Metric m);  // e.g. "minimum TTC (s)"
// Whether a metric is a rate over episodes (Wilson interval) rather than a mean (t interval).
bool IsRate(Metric m);
// Whether a metric is a mean of per-episode ratios in [0, 1] (the TTC < 1 s ratio), whose interval
// is RatioMeanConfidenceInterval's (a t interval on the logit scale), so that it stays in [0, 1].
bool IsRatio(Metric m);
// The interval method of a metric in summary.json: "wilson", "logit_t" or "t".
const char* IntervalName(Metric m);

// The value of `m` for one episode (min TTC capped at ttc_cap_s; rates as 0/1).
double MetricValue(const EpisodeMetrics& e, Metric m, double ttc_cap_s);

struct Summary {
  int episodes = 0;
  double ttc_cap_s = kDefaultTtcCapS;
  MeanCi metric[kNumMetrics];
};
Summary Summarise(const std::vector<EpisodeMetrics>& episodes, double ttc_cap_s);

// episodes.csv: header then one row per episode (the EpisodeMetrics fields in order; booleans 0/1,
// "inf" for an infinite minimum TTC).
std::string EpisodesCsv(const std::vector<EpisodeMetrics>& episodes);
// Reads episodes.csv back. InvalidArgument naming the file and the missing column.
absl::StatusOr<std::vector<EpisodeMetrics>> ReadEpisodesCsv(const std::string& path);

// summary.json: {"label", "episodes", "ttc_cap_s", "metrics": {name: {mean, sd, ci_low, ci_high,
// n, interval}}} plus the RunInfo's checkpoint fields; interval is IntervalName.
std::string SummaryJson(const Summary& summary, const proto::RunInfo& info);
// The printed table: one line per metric with mean, 95% interval and n.
std::string SummaryTable(const Summary& summary, const std::string& title);

// A JSON string literal of `s` (quotes and escapes).
std::string JsonString(const std::string& s);
// A JSON number, or null for NaN / infinity.
std::string JsonNumber(double v);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_METRICS_H_
