// `avdrl-evaluator intervene`: causal claims tested by intervention (docs/causal.md,
// "Interventions"). For every lane change of an evaluation trace, the episode is replayed with the
// same deterministic policy to a few offsets before the lane-change point; there the scene is
// branched (sim::HighwayEnv is a value), one neighbour of the ego (the vehicle in one observation
// slot) is intervened on (common/sim/intervention.h), and the policy drives on. Each branch is
// compared with the unmodified branch, which must reproduce the trace exactly:
//
//   outcome   the same lane change (same source and target lane) is cancelled (none within the
//             horizon), delayed or advanced (its point moved by at least `shift_tolerance_s`), or
//             unchanged; the horizon runs `after_s` past the original point
//   actions   the mean change of throttle and steering over the `window_s` after the branch point
//   attention the mean change of each head's weight on each slot over the same window
//
// Per subtype, offset, slot and kind, the rates come with Wilson intervals (EffectRow). With the
// spatial ICD of the same trace (evaluator/causality.h, computed here for the chosen heads), each
// ICD edge at the ego is marked confirmed, contradicted, inconclusive or untested (IcdVerdict).
#ifndef AVDRL_EVALUATOR_INTERVENE_H_
#define AVDRL_EVALUATOR_INTERVENE_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/sim/intervention.h"
#include "evaluator/checkpoint_source.h"
#include "evaluator/lane_change.h"
#include "evaluator/stats.h"
#include "evaluator/trace_io.h"

namespace avdrl::evaluator {

inline constexpr char kInterventionSectionBegin[] = "<!-- avdrl-interventions:begin -->";
inline constexpr char kInterventionSectionEnd[] = "<!-- avdrl-interventions:end -->";

struct InterveneOptions {
  std::vector<double> offsets_s = {0.4, 1, 2, 4};  // branch points before the lane-change point
  std::vector<sim::InterventionKind> kinds = {sim::kAllInterventions.begin(), sim::kAllInterventions.end()};
  sim::InterventionParams params;
  double after_s = 4;              // a branch runs to the original point + this (or its end)
  double window_s = 2;             // actions and attention compared over this after the branch point
  double shift_tolerance_s = 1;    // a lane-change point moved by at least this: delayed/advanced
  double reversal_window_s = 2;    // lane-change detection (lane_change.h), as `run` and `causal`
  int max_lane_changes = 0;        // 0: every lane change of the trace
  int threads = 0;                 // 0: all cores
  bool progress = true;
  // The ICD verdicts: spatial ICD per subtype on these heads (1-based; empty: every head).
  std::vector<int> icd_heads;
  double icd_alpha = 0.01;
  double icd_spatial_window_s = 10;
  double verdict_offset_s = 1;     // the offset whose branches decide the verdicts
  double effect_threshold = 0.1;   // an effect: some kind's changed-rate interval lies above this
  int min_branches = 5;            // fewer feasible branches of a slot: untested
};
// InvalidArgument naming the option for a bad value.
absl::Status ValidateInterveneOptions(const InterveneOptions& options);

enum class BranchOutcome : int { kUnchanged = 0, kCancelled = 1, kDelayed = 2, kAdvanced = 3 };
const char* BranchOutcomeName(BranchOutcome outcome);  // "unchanged", "cancelled", ...

// One lane change of the trace to branch from.
struct BranchEvent {
  int event = 0;          // index over the trace, in episode order
  int episode_index = 0;  // into the trace's episodes
  int episode = 0;        // the episode's number (EpisodeTrace.episode)
  LaneChange change;
};
// The kept lane changes of every episode (DetectLaneChanges on the ego's lane samples).
std::vector<BranchEvent> FindLaneChangeEvents(const Trace& trace, double reversal_window_s);

// One branch: an intervention (or none, the control) at one offset before one lane change.
struct BranchRecord {
  int event = 0;
  int episode = 0;
  LaneChangeType type = LaneChangeType::kLeftFromRight;
  int change_step = 0;             // the original lane-change point
  double offset_s = 0;
  int branch_step = 0;             // change_step - offset in steps
  int slot = 0;                    // 0 for the control
  int vehicle = -1;                // the slot's vehicle at the branch point (-1 for the control)
  sim::InterventionKind kind = sim::InterventionKind::kNone;
  bool feasible = true;
  std::string note;                // why not feasible
  int new_change_step = -1;        // the branch's matching lane change (-1: none in the horizon)
  BranchOutcome outcome = BranchOutcome::kUnchanged;
  bool crashed = false;            // the branch crashed or left the road within its horizon
  int steps = 0;                   // policy steps the branch ran
  double d_throttle = 0;           // mean over the window of branch - control
  double d_steering = 0;
  std::vector<double> d_attention; // [head * 7 + slot], mean over the window of branch - control
};

// Every branch of one lane change (the controls first, one per offset; then per offset, slot and
// kind in order). Offsets whose branch point would lie before the episode's start are skipped;
// empty slots give no branch. FailedPrecondition when the replay's observation differs from the
// trace's at some step (the checkpoint or simulator is not the trace's) or the policy is
// stochastic; Internal when the unmodified branch misses the trace's lane change.
absl::StatusOr<std::vector<BranchRecord>> BranchLaneChange(const EvalPolicy& policy,
                                                           const proto::EpisodeTrace& episode,
                                                           const BranchEvent& event,
                                                           const InterveneOptions& options);

// Rates over the feasible branches of one subtype, offset, slot and kind.
struct EffectRow {
  LaneChangeType type = LaneChangeType::kLeftFromRight;
  double offset_s = 0;
  int slot = 0;
  sim::InterventionKind kind = sim::InterventionKind::kRemove;
  int branches = 0;     // feasible
  int infeasible = 0;
  int cancelled = 0, delayed = 0, advanced = 0, crashed = 0;
  MeanCi changed;       // cancelled + delayed + advanced, Wilson interval
  MeanCi cancelled_rate;
  double d_throttle = 0, d_steering = 0;  // means over the branches
  std::vector<double> d_attention_slot;   // per head: the mean change of the weight on `slot`
};
// Rows in (type, offset, slot, kind) order; only combinations with at least one branch.
std::vector<EffectRow> SummarizeEffects(const std::vector<BranchRecord>& branches, int heads);

// An ICD edge at the ego (spatial, one head, one subtype) against the interventions on the slot at
// its other end, at options.verdict_offset_s.
struct IcdVerdict {
  int head = 1;
  LaneChangeType type = LaneChangeType::kLeftFromRight;
  int slot = 0;
  std::string edge;        // "ego <-o left_leader"
  bool icd_allows_cause = false;  // the mark at the slot is not an arrowhead: it may cause the ego
  std::string evidence;    // "effect", "no effect", "inconclusive", "untested"
  std::string verdict;     // "confirmed", "contradicted", "inconclusive", "untested"
  std::string detail;      // the kind and interval that decided
};
std::vector<IcdVerdict> JudgeIcdEdges(const std::vector<EffectRow>& effects, int head,
                                      LaneChangeType type, const std::vector<std::string>& edge_lines,
                                      const InterveneOptions& options);

struct InterveneCommandOptions {
  std::string checkpoint;  // the policy that recorded the trace (a file)
  std::string trace;       // a run folder (its trace.pb) or a trace file
  std::string out_dir;
  InterveneOptions intervene;
  std::string gnuplot;
  std::string dot_program = "dot";
};
// Writes branches.csv, effects.csv, icd_verdicts.csv, figures, the ICD graphs (icd_head<H>/) and
// index.html into out_dir; when out_dir lies inside the trace's run folder and that folder has an
// index.html, puts an "Interventions" section linking it into the run's report.
absl::Status InterveneCommand(const InterveneCommandOptions& options, std::ostream* out);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_INTERVENE_H_
