// The paper's explainability analyses of attention traces (section IV-B, Figures 7 and 8), plus
// per-head summaries:
//
//  * Spatial (Fig. 7): for each lane-change subtype and head, the attention weight of the
//    target-lane leader (the left leader before a left change, the right leader before a right
//    change) against its normalised distance (centre distance / the perception distance, clipped
//    to [0, 1]) over the `spatial_window_s` before each lane-change point: a 2D histogram and
//    Pearson's r. Only steps before the point while the ego is still in the source lane count (so
//    the slot is the target lane's leader), and only those where that slot holds a vehicle.
//  * Temporal (Fig. 8): the weights of the leaders of the three lanes (slots leader, left leader,
//    right leader, relative to the ego's lane at each step) for every head from
//    `temporal_before_s` before to `temporal_after_s` after the lane-change point, for chosen lane
//    changes (default: the first of each subtype), and their mean and standard deviation over all
//    lane changes of a subtype (an absent slot contributes its weight 0).
//  * Heads: per head and slot, the mean weight over all steps (the share of attention, summing to
//    1 over the slots), the slot's presence rate, the mean weight when present, and Pearson's r of
//    the weight with the slot's distance over the steps where it is present.
//
// The Explainer accumulates episode by episode (constant memory per episode); not thread-safe.
#ifndef AVDRL_EVALUATOR_EXPLAIN_H_
#define AVDRL_EVALUATOR_EXPLAIN_H_

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "common/sim/observation.h"
#include "evaluator/lane_change.h"
#include "evaluator/stats.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

struct ExplainOptions {
  double spatial_window_s = 10;    // the paper's 10 s before the lane-change point
  double temporal_before_s = 10;   // Fig. 8's span around the point
  double temporal_after_s = 5;
  int distance_bins = 20;          // histogram bins on the normalised distance [0, 1]
  int weight_bins = 20;            // histogram bins on the attention weight [0, 1]
  double reversal_window_s = 2;    // lane-change detection (proto::LaneChangeOptions)
  // Lane changes to plot over time, as (episode, lane-change step); empty: the first of each
  // subtype in episode order.
  std::vector<std::pair<int, int>> chosen;
};

// The leaders of the three lanes, in the order the temporal analysis reports them.
inline constexpr std::array<int, 3> kLeaderSlots = {sim::kSlotLeader, sim::kSlotLeftLeader,
                                                    sim::kSlotRightLeader};
// The slot holding the target lane's leader while the ego is still in the source lane.
int TargetLeaderSlot(LaneChangeType type);

struct LaneChangeEvent {
  int id = 0;             // index in Explainer::events()
  int episode = 0;
  uint64_t seed = 0;
  LaneChange change;
  double time_s = 0;      // the lane-change point's time
  int spatial_points = 0; // steps of its window that entered the spatial analysis
};

struct SpatialPoint {
  int event = 0;
  int episode = 0;
  int step = 0;
  double rel_time_s = 0;       // < 0: before the lane-change point
  double distance_norm = 0;    // target-lane leader's distance / distance scale, in [0, 1]
  double distance_m = 0;
  std::vector<double> weight;  // per head
};

// One step of a temporal series: offset steps from the lane-change point.
struct TemporalSample {
  int offset = 0;
  bool valid = false;                       // the step exists in the episode
  int step = 0;
  int lane = 0;
  std::array<bool, 3> present{};            // per kLeaderSlots
  std::vector<std::array<double, 3>> weight;  // [head][leader slot]
};

struct TemporalExample {
  LaneChangeEvent event;
  std::vector<TemporalSample> samples;  // offsets -before..after
};

// Mean and spread over the lane changes of one subtype at each offset.
struct TemporalMeanPoint {
  int offset = 0;
  int n = 0;                                  // lane changes with this step inside their episode
  std::vector<std::array<double, 3>> mean;    // [head][leader slot]
  std::vector<std::array<double, 3>> sd;      // sample standard deviation (0 when n < 2)
};

struct HeadSlotSummary {
  double share = 0;              // mean weight over all steps
  double presence_rate = 0;      // fraction of steps with the slot present
  double mean_when_present = 0;  // NaN when never present
  double corr_distance = 0;      // Pearson r of weight and distance when present (NaN if < 2)
  int64_t n_present = 0;
};

class Explainer {
 public:
  // REQUIRES: a header TraceReader accepted.
  Explainer(const proto::TraceHeader& header, ExplainOptions options);

  void AddEpisode(const proto::EpisodeTrace& episode);

  int heads() const { return heads_; }
  double policy_dt_s() const { return dt_s_; }
  const ExplainOptions& options() const { return options_; }
  const proto::TraceHeader& header() const { return header_; }
  int64_t steps() const { return steps_; }
  int episodes() const { return episodes_; }
  const std::vector<LaneChangeEvent>& events() const { return events_; }
  int EventCount(LaneChangeType type) const;

  const std::vector<SpatialPoint>& spatial_points(LaneChangeType type) const {
    return spatial_[static_cast<int>(type)];
  }
  // REQUIRES: 0 <= head < heads().
  Histogram2D SpatialHistogram(LaneChangeType type, int head) const;
  double SpatialCorrelation(LaneChangeType type, int head) const;

  const std::vector<TemporalExample>& examples() const { return examples_; }
  // The chosen lane changes that no episode had.
  std::vector<std::pair<int, int>> MissingChosen() const;
  std::vector<TemporalMeanPoint> TemporalMean(LaneChangeType type) const;

  HeadSlotSummary HeadSummary(int head, int slot) const;

 private:
  struct MeanAccumulator {
    std::vector<int> n;                           // per offset
    std::vector<std::vector<double>> sum, sumsq;  // [offset][head * 3 + k]
  };
  bool IsChosen(const LaneChangeEvent& e) const;
  TemporalExample MakeExample(const proto::EpisodeTrace& ep, const LaneChangeEvent& e) const;

  proto::TraceHeader header_;
  ExplainOptions options_;
  int heads_;
  int lanes_count_;
  double dt_s_;
  double distance_scale_m_;
  int reversal_steps_, spatial_steps_, before_steps_, after_steps_;

  int64_t steps_ = 0;
  int episodes_ = 0;
  std::vector<LaneChangeEvent> events_;
  std::array<std::vector<SpatialPoint>, kNumLaneChangeTypes> spatial_;
  std::array<bool, kNumLaneChangeTypes> have_example_{};
  std::vector<TemporalExample> examples_;
  std::array<MeanAccumulator, kNumLaneChangeTypes> mean_;
  // Head summaries: [head * 7 + slot].
  std::vector<double> weight_sum_, weight_sum_present_;
  std::vector<RunningCorrelation> corr_;
  std::array<int64_t, sim::kObsRows> present_count_{};
};

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_EXPLAIN_H_
