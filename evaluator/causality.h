// The paper's causal analysis of attention traces (section IV-C, Figures 9 and 10), on
// common/causal's ICD and TS-ICD. docs/evaluator.md "Causality" gives every choice against the
// paper's text.
//
//  * Spatial (Fig. 9): for each lane-change subtype, ICD over the 7 observation slots (nodes
//    ego, leader, follower, left_leader, left_follower, right_leader, right_follower: the slot
//    names, relative to the ego's lane at each step) on one head's attention weights. The samples
//    are the steps in the `spatial_window_s` before each lane-change point while the ego is still
//    in the source lane (as the explainability's Fig. 7 analysis), pooled over the subtype's lane
//    changes: A is (7 x S), one row per slot, one column per step; n = S.
//  * Temporal (Fig. 10): for each subtype, TS-ICD with a window of 3 time slices over the same 7
//    variables: t-2 = the lane-change point - `temporal_step_s`, t-1 = the point, t = the point +
//    `temporal_step_s`. Each lane change whose three steps lie inside its episode is one sample
//    (one window; the windows are not slid over a long series): A is (21 x L), rows in TS-ICD's
//    node order (every slot at t, then at t-1, then at t-2), one column per lane change; n = L.
//  * Correlation: CLEANN's uncentred K = A A^T normalised by its diagonal (the paper's
//    definition, docs/causal.md) or, for sensitivity checks, Pearson's r of the samples.
//  * A slot that got (numerically) no attention in a subtype's samples -- typically the right
//    slots before a left change from the rightmost lane, which has no right lane -- has no
//    defined correlation and is left out of that subtype's graph (listed as excluded); in the
//    temporal analysis a slot is left out when any of its three slices has no attention.
//  * A subtype with fewer samples than nodes + 2 (below which some CI test of ICD could have
//    n - |Z| - 3 < 1) is reported as too few, not analysed.
//
// CausalCollector accumulates episode by episode; not thread-safe. The files, figures and HTML
// section written from the results are evaluator/causality_report.h's.
#ifndef AVDRL_EVALUATOR_CAUSALITY_H_
#define AVDRL_EVALUATOR_CAUSALITY_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/causal/causal_command.h"
#include "common/sim/observation.h"
#include "evaluator/lane_change.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

// TS-ICD's window over t-2, t-1, t (the paper's three time points).
inline constexpr int kCausalTemporalWindow = 3;

enum class CausalCorrelation {
  kAttention,  // CLEANN: K = A A^T, rho_ij = K_ij / sqrt(K_ii K_jj) (the paper's definition)
  kPearson,    // Pearson's r of the samples (centred), for sensitivity checks
};
// "attention" or "pearson".
const char* CausalCorrelationName(CausalCorrelation c);
// InvalidArgument naming the text for anything else.
absl::StatusOr<CausalCorrelation> ParseCausalCorrelation(const std::string& text);

struct CausalTraceOptions {
  int head = 1;                           // 1-based; the paper uses head 1
  double alpha = causal::kDefaultAlpha;   // independent iff p-value > alpha
  double spatial_window_s = 10;           // the paper's "10 seconds before the lane change"
  double temporal_step_s = 5;             // the paper's 5 s between t-2, t-1 and t
  double reversal_window_s = 2;           // lane-change detection (lane_change.h)
  CausalCorrelation correlation = CausalCorrelation::kAttention;
};

// One step in the window before a lane change.
struct CausalSpatialSample {
  int event = 0;               // the lane change's index over the whole trace (lane_changes.csv)
  int episode = 0;
  int step = 0;
  double rel_time_s = 0;       // < 0: before the lane-change point
  std::array<double, sim::kObsRows> weight{};  // the head's weight per slot
};

// One lane change's three time points.
struct CausalTemporalSample {
  int event = 0;
  int episode = 0;
  int step = 0;  // the lane-change point (t-1)
  // [lag][slot]: lag 0 = t (point + step), 1 = t-1 (the point), 2 = t-2 (point - step).
  std::array<std::array<double, sim::kObsRows>, kCausalTemporalWindow> weight{};
};

class CausalCollector {
 public:
  // InvalidArgument for a head outside 1..H, non-positive windows, or alpha outside (0, 1);
  // FailedPrecondition for a trace without attention weights (the MLP baseline).
  // REQUIRES: a header TraceReader accepted.
  static absl::StatusOr<CausalCollector> Create(const proto::TraceHeader& header,
                                                const CausalTraceOptions& options);

  void AddEpisode(const proto::EpisodeTrace& episode);

  const CausalTraceOptions& options() const { return options_; }
  const proto::TraceHeader& header() const { return header_; }
  int episodes() const { return episodes_; }
  int64_t steps() const { return steps_; }
  int spatial_window_steps() const { return spatial_steps_; }
  int temporal_step_steps() const { return temporal_steps_; }

  int LaneChanges(LaneChangeType type) const { return lane_changes_[Index(type)]; }
  // Lane changes left out of the temporal analysis: t-2 or t outside their episode.
  int TemporalOutside(LaneChangeType type) const { return temporal_outside_[Index(type)]; }
  const std::vector<CausalSpatialSample>& spatial(LaneChangeType type) const {
    return spatial_[Index(type)];
  }
  const std::vector<CausalTemporalSample>& temporal(LaneChangeType type) const {
    return temporal_[Index(type)];
  }

 private:
  CausalCollector(const proto::TraceHeader& header, const CausalTraceOptions& options);
  static int Index(LaneChangeType type) { return static_cast<int>(type); }

  // Constant after construction.
  proto::TraceHeader header_;
  CausalTraceOptions options_;
  int lanes_count_ = 0;
  double dt_s_ = 0;
  int reversal_steps_ = 0, spatial_steps_ = 0, temporal_steps_ = 0;

  int episodes_ = 0;
  int64_t steps_ = 0;
  int events_ = 0;
  std::array<int, kNumLaneChangeTypes> lane_changes_{};
  std::array<int, kNumLaneChangeTypes> temporal_outside_{};
  std::array<std::vector<CausalSpatialSample>, kNumLaneChangeTypes> spatial_;
  std::array<std::vector<CausalTemporalSample>, kNumLaneChangeTypes> temporal_;
};

enum class CausalKind { kSpatial, kTemporal };
const char* CausalKindName(CausalKind kind);  // "spatial", "temporal"

enum class CausalOutcome {
  kOk,
  kNoLaneChanges,
  kTooFewSamples,  // fewer samples than nodes + 2, or fewer than 2 slots with attention
  kFailed,         // the CI tests failed (e.g. a singular correlation sub-matrix)
};
const char* CausalOutcomeName(CausalOutcome outcome);  // "ok", "no_lane_changes", ...

// The analysis of one subtype.
struct SubtypeCausality {
  CausalKind kind = CausalKind::kSpatial;
  LaneChangeType type = LaneChangeType::kLeftFromRight;
  int lane_changes = 0;                // of the subtype
  int64_t samples = 0;                 // n: steps (spatial) or lane changes (temporal)
  std::vector<int> slots;              // the analysed slots, ascending
  std::vector<int> excluded_slots;     // slots without attention in the samples
  std::vector<std::string> variables;  // names of `slots`
  int64_t min_samples = 0;             // nodes + 2
  CausalOutcome outcome = CausalOutcome::kNoLaneChanges;
  std::string message;                 // why not kOk, a sentence ("too few samples: ...")
  Eigen::MatrixXd correlation;         // (nodes x nodes) in node order; empty unless computed
  std::optional<causal::CausalAnalysis> analysis;  // set iff kOk
};

// The analyses of one subtype from the collected samples (the options' head, alpha and
// correlation). Data problems are outcomes, never errors.
SubtypeCausality AnalyzeSpatialCausality(const CausalCollector& collector, LaneChangeType type);
SubtypeCausality AnalyzeTemporalCausality(const CausalCollector& collector, LaneChangeType type);
// Spatial for the four subtypes, then temporal for the four.
std::vector<SubtypeCausality> AnalyzeCausality(const CausalCollector& collector);

// The names of observation slots ("ego", "leader", ...), in the given order.
std::vector<std::string> CausalSlotNames(const std::vector<int>& slots);
// The edge lines ("ego <-o left_leader") of an analysis; empty unless kOk.
std::vector<std::string> CausalEdgeLines(const SubtypeCausality& result);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_CAUSALITY_H_
