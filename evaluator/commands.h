// The avdrl-evaluator subcommands as functions (the binary is a thin CLI11 layer over these, and
// tests call them directly): run, follow, explain, compare, trace-csv. docs/evaluator.md.
#ifndef AVDRL_EVALUATOR_COMMANDS_H_
#define AVDRL_EVALUATOR_COMMANDS_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "evaluator/checkpoint_source.h"
#include "evaluator/compare.h"
#include "evaluator/study.h"
#include "evaluator/explain_report.h"
#include "evaluator/metrics.h"

namespace avdrl::evaluator {

inline constexpr char kSummaryFileName[] = "summary.json";
inline constexpr char kReportFileName[] = "index.html";
inline constexpr char kCurveFileName[] = "curve.csv";
inline constexpr char kExplainFolder[] = "explain";
inline constexpr char kReplayFolder[] = "replays";

// How to evaluate a policy (shared by run and follow).
struct EvaluationOptions {
  int episodes = 100;
  uint64_t seed = 0;
  bool stochastic = false;
  int threads = 0;                       // 0: all cores
  std::string label;                     // empty: derived from the checkpoint
  std::optional<proto::SimConfig> sim_override;
  double ttc_cap_s = kDefaultTtcCapS;
  bool write_trace = true;               // trace.pb
  bool trace_csv = false;                // trace.csv as well
  bool explain = true;                   // explain/ and its report section
  ExplainOptions explain_options;        // includes the lane-change reversal window
  bool progress = true;                  // the progress bar on stderr
  // Replays (evaluator/replay.h) of the first lane change of each subtype and the first crash,
  // in replays/ and linked from the report (not for sampled actions or the random driver).
  bool replays = true;
  bool replay_mp4 = false;               // also an MP4 of each (when ffmpeg runs)
  std::string ffmpeg = "ffmpeg";
  const std::atomic<bool>* stop = nullptr;
  std::string gnuplot;                   // "" : FigureRenderer's default
  // A lane change of explain_options.chosen that no episode had: true, EvaluatePolicy writes
  // every output (the report names it too) and then returns NotFound naming it (what `run
  // --lane-change` wants); false, a warning (the follower, whose checkpoints differ).
  bool missing_lane_changes_are_errors = true;
};

// Evaluates a loaded policy into out_dir: episodes.csv, summary.json, run_info.pbtxt, trace.pb
// (+ trace.csv), explain/, index.html; prints the summary table to *out. Returns the summary, or
// (after writing everything) NotFound naming the lane changes of explain_options.chosen that no
// episode had, when missing_lane_changes_are_errors.
absl::StatusOr<Summary> EvaluatePolicy(const EvalPolicy& policy, const EvaluationOptions& options,
                                       const std::string& out_dir, std::ostream* out);

struct RunCommandOptions {
  std::string checkpoint;  // PATH or tcp://HOST:PORT[@latest|@VERSION]
  // A scripted ego instead of a checkpoint ("idm", "random": ParseScriptedDriver), evaluated in
  // eval.sim_override, or the paper's highway (the sim section of the preset "paper") without one.
  std::string policy;
  std::string out_dir;
  std::chrono::milliseconds timeout{10000};  // deadline of a learner request
  service::ControlClient::SocketSetup socket_setup;  // e.g. CURVE client keys (learner sources)
  EvaluationOptions eval;
};
absl::Status RunCommand(const RunCommandOptions& options, std::ostream* out);

struct FollowCommandOptions {
  std::string learner;     // tcp://HOST:PORT
  std::string out_dir;     // curve.csv, index.html and one folder v<VERSION>/ per checkpoint
  std::chrono::milliseconds timeout{10000};
  std::chrono::milliseconds poll{10000};     // between two polls
  service::ControlClient::SocketSetup socket_setup;  // e.g. CURVE client keys
  int max_checkpoints = 0;                   // stop after evaluating this many (0: no limit)
  std::chrono::milliseconds idle_timeout{0}; // stop after this long without a new one (0: never)
  bool stop_when_done = true;                // stop once the learner reports done and its last
                                             // checkpoint is evaluated
  // The learner's run dir, readable here (same machine or shared volume); empty: none. When the
  // learner reports done, or does not answer (it exits when training is done), the follower
  // also evaluates the checkpoint files of RUN_DIR/checkpoints/ (ckpt-<version>.pb, latest.pb)
  // whose versions are not in the curve yet, oldest first; and it stops by itself, with
  // stop_when_done, once those are evaluated and latest.pb shows the run complete (PPO phase,
  // train.total_env_steps reached), even if it never saw the learner's "done".
  std::string run_dir;
  EvaluationOptions eval;
};
// Polls the learner's status and evaluates each checkpoint it wrote since the last one evaluated
// (those it still keeps: Status.checkpoint_versions), oldest first; the first round takes the
// latest. A version the learner pruned before it was pulled is skipped with a warning; a pull
// the learner does not answer ends the round (the next round, or run_dir's files, retries it).
// Checkpoint versions already in curve.csv are skipped (a restarted follower continues the
// curve); curve.csv's rows are kept in version order. Returns OK when it stopped by itself or
// was asked to stop; an unreachable learner is retried until idle_timeout.
absl::Status FollowCommand(const FollowCommandOptions& options, std::ostream* out);

// The checkpoint files of a run dir's checkpoints/ folder by policy version, oldest first: the
// numbered ckpt-<version>.pb files and latest.pb (listed under its own version when no numbered
// file has it). Reads only the file names, and latest.pb; an absent folder gives an empty list.
struct RunDirCheckpoints {
  std::vector<std::pair<int64_t, std::string>> files;  // (version, path)
  bool complete = false;  // latest.pb: PPO phase with train.total_env_steps reached
  std::optional<int64_t> latest_version;               // latest.pb's version, when present
};
absl::StatusOr<RunDirCheckpoints> ListRunDirCheckpoints(const std::string& run_dir);

struct ExplainCommandOptions {
  std::string trace;       // a trace file or a run folder holding trace.pb
  std::string out_dir;
  ExplainOptions explain;
  double ttc_cap_s = kDefaultTtcCapS;
  std::string gnuplot;
};
// The explainability report of a trace (and the driving metrics recomputed from it).
absl::Status ExplainCommand(const ExplainCommandOptions& options, std::ostream* out);

struct CompareCommandOptions {
  std::vector<std::string> run_dirs;
  std::string out_dir;
  CompareOptions compare;
  std::string gnuplot;
};
absl::Status CompareCommand(const CompareCommandOptions& options, std::ostream* out);

// `study`: run folders named <model>-s<seed> (evaluator/study.h), the first model the reference.
struct StudyCommandOptions {
  std::vector<std::string> run_dirs;
  std::string idm_dir;  // optional: the scripted IDM ego on the same episodes
  std::string out_dir;
  StudyOptions study;
  std::string gnuplot;
};
absl::Status StudyCommand(const StudyCommandOptions& options, std::ostream* out);

// Parses "EPISODE:STEP" (a lane change to plot). InvalidArgument naming the text otherwise.
absl::StatusOr<std::pair<int, int>> ParseLaneChangeRef(const std::string& text);

// The curve row of one evaluated checkpoint: the columns of curve.csv.
std::vector<std::string> CurveColumns();
std::vector<double> CurveRow(const proto::CheckpointInfo& info, const Summary& summary);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_COMMANDS_H_
