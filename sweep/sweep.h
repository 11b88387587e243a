// Training sweeps (avdrl-sweep, docs/tuning.md): a sweep file (proto/sweep.proto) becomes a plan of
// trials (one configuration x one seed each), every trial a run of avdrl-train with --set
// overrides, pruned by the median rule at its rungs, evaluated by avdrl-evaluator on fixed seeds,
// and ranked. The state of every trial lives in its folder, so a killed sweep resumes where it
// stopped.
//
// Sweep folder:
//   sweep.pbtxt                  the sweep file as read
//   trials/<name>/state.pbtxt    proto::SweepTrialState
//   trials/<name>/overrides.txt  the trial's --set list, one a line
//   trials/<name>/run/           the avdrl-train run dir (metrics.csv, checkpoints/, train.log)
//   trials/<name>/eval/          the avdrl-evaluator run (episodes.csv, summary.json, index.html)
//   trials/<name>/console.log    what avdrl-train and avdrl-evaluator printed
//   results.csv                  the configurations, ranked; trials.csv: every trial
//   index.html                   the ranked table, the objective against every varied field and
//                                the learning curves of the best configurations
#ifndef AVDRL_SWEEP_SWEEP_H_
#define AVDRL_SWEEP_SWEEP_H_

#include <atomic>
#include <cstdint>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/run.pb.h"
#include "proto/sweep.pb.h"

namespace avdrl::sweep {

// One configuration trained with one seed.
struct Trial {
  int config = 0;                                          // configuration index, from 0
  uint64_t seed = 0;                                       // train.seed
  std::string name;                                        // "c003-s1"
  std::vector<std::pair<std::string, std::string>> varied;  // field -> value, the sweep's parameters
  std::vector<std::string> sets;                           // every --set of the trial, in order
};

struct SweepPlan {
  proto::SweepConfig sweep;
  std::string base_config_path;  // resolved; empty for a preset
  std::string base_preset;
  int64_t total_env_steps = 0;   // per trial
  std::vector<int64_t> rung_steps;
  int configs = 0;
  std::vector<Trial> trials;     // configuration-major: every seed of configuration 0 first
  // The most threads one trial's updates use (ppo.num_threads, imitation.num_threads over the
  // trials); the default `parallel` is the cores divided by it, so that trials never share a core.
  int update_threads = 1;
};

// Checks a sweep file's fields (InvalidArgument naming the field): one base, parameters with a
// field and values or a finite range (grid search: values only), unique fields, trials and
// parallel in range, increasing rung fractions in (0, 1), known objective metrics, finite weights
// and bounds.
absl::Status ValidateSweepConfig(const proto::SweepConfig& sweep);

// Reads and validates a sweep file (unknown fields are errors, as everywhere).
absl::StatusOr<proto::SweepConfig> LoadSweepConfig(const std::string& path);

// The trials of a sweep: grid combinations or random draws (Rng(sweep_seed)), times the
// seeds. Every trial's RunConfig is built and validated here (rl::ApplyConfigOverrides), so a
// bad value fails before anything runs, naming the trial. `sweep_file_dir` resolves a relative
// base_config.
absl::StatusOr<SweepPlan> PlanSweep(const proto::SweepConfig& sweep, const std::string& sweep_file_dir);

// The RunConfig a trial trains (the base plus the trial's overrides).
absl::StatusOr<proto::RunConfig> TrialRunConfig(const SweepPlan& plan, const Trial& trial);

// The median rule: prune when at least min_trials values are known at the rung, counting this
// one, and `value` is below the median of the `earlier` ones. NaN values count as -infinity.
struct PruneDecision {
  bool prune = false;
  double median = 0;  // nan when too few
};
PruneDecision MedianRule(const std::vector<double>& earlier, double value, int min_trials);

// The objective of an evaluation: sum of weight * metric mean (no terms: episode_return), from
// metric name -> mean. InvalidArgument for a metric that is not there.
absl::StatusOr<double> Objective(const proto::SweepObjective& objective,
                                 const google::protobuf::Map<std::string, double>& metrics);

// One configuration's result over its seeds.
struct ConfigResult {
  int config = 0;
  int rank = 0;                 // 1 = best
  int seeds_done = 0;           // evaluated seeds
  int seeds_pruned = 0;
  int seeds_failed = 0;
  double objective = 0;         // mean over evaluated seeds (nan when none)
  double objective_sd = 0;      // over seeds (0 with one)
  bool feasible = false;        // mean crash and off-road rates within the bounds
  std::vector<std::pair<std::string, double>> metric_means;  // over seeds
};

// Ranks configurations: evaluated and feasible first (by objective, descending), then evaluated
// but infeasible, then those with no evaluated seed (pruned or failed); ties by index.
// `states[i]` is the state of plan.trials[i].
std::vector<ConfigResult> RankConfigs(const SweepPlan& plan,
                                      const std::vector<proto::SweepTrialState>& states);

// results.csv (one row per configuration, ranked) and trials.csv (one row per trial).
std::string ResultsCsv(const SweepPlan& plan, const std::vector<ConfigResult>& ranked);
std::string TrialsCsv(const SweepPlan& plan, const std::vector<proto::SweepTrialState>& states);

struct RunnerOptions {
  std::string sweep_dir;
  std::string bin_dir;                      // avdrl-train and avdrl-evaluator
  int parallel = 1;                         // trials at once
  const std::atomic<bool>* stop = nullptr;  // raised: children get SIGINT, the sweep returns Cancelled
  std::ostream* console = nullptr;          // progress lines
};

// Runs (or resumes) every trial not yet done, then writes results.csv, trials.csv and index.html.
// One avdrl-sweep at a time per folder (an flock on DIR/.lock). Trials are taken in plan order by
// `parallel` workers; a trial at a rung waits until every
// earlier trial has passed that rung (or stopped before it), so pruning decisions do not depend on
// timing. A trial that fails is recorded FAILED with the reason and the sweep goes on; resume
// retries it.
absl::Status RunSweep(const SweepPlan& plan, const RunnerOptions& options);

// Reads every trial's state (PENDING for a trial without one); DataLoss naming the trial for a
// state file that does not parse.
absl::StatusOr<std::vector<proto::SweepTrialState>> ReadTrialStates(const SweepPlan& plan,
                                                                    const std::string& sweep_dir);

// FailedPrecondition when sweep_dir holds another sweep (its sweep.pbtxt differs from the plan's in
// anything but `parallel`); OK for a folder without one.
absl::Status CheckSameSweep(const SweepPlan& plan, const std::string& sweep_dir);

// results.csv, trials.csv and index.html from the trials' states and metrics.
absl::Status WriteSweepResults(const SweepPlan& plan, const std::vector<proto::SweepTrialState>& states,
                               const std::string& sweep_dir);

}  // namespace avdrl::sweep

#endif  // AVDRL_SWEEP_SWEEP_H_
