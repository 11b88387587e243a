// Learning curves across runs (`avdrl-evaluator curves RUN_DIR... --out DIR`): the metrics.csv
// columns that matter against policy steps, one line per run, and the mean with a band (+- one
// standard deviation across seeds) for runs that are seeds of one config (their config.pbtxt equal
// once train.seed, train.expert_checkpoint (each seed's own expert) and the service sections are
// left out). Writes DIR/index.html, DIR/figures/
// (per column: NAME.csv, NAME.gp, NAME.svg, NAME.png) and DIR/runs.csv.
#ifndef AVDRL_EVALUATOR_CURVES_H_
#define AVDRL_EVALUATOR_CURVES_H_

#include <atomic>
#include <chrono>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace avdrl::evaluator {

// The columns drawn by default, in order (those no run has are skipped).
const std::vector<std::string>& DefaultCurveColumns();

struct CurvesOptions {
  std::vector<std::string> run_dirs;  // each with metrics.csv and config.pbtxt
  std::string out_dir;
  std::vector<std::string> columns;   // empty: DefaultCurveColumns()
  std::string gnuplot;                // "": FigureRenderer's default
  // > 0: redraw every this long until *stop (or max_refreshes redraws, when > 0).
  std::chrono::milliseconds watch{0};
  int max_refreshes = 0;
  const std::atomic<bool>* stop = nullptr;
};

// One seed group: the runs of one config (label: the first run's name, "+ N seeds").
struct CurveGroup {
  std::string label;
  std::vector<int> runs;  // indices into the run list
};

// Groups runs by config minus seed, in order of first appearance. `configs` are the runs'
// config.pbtxt texts (already parsed and re-serialised by the caller, or raw text).
std::vector<CurveGroup> GroupRunsBySeed(const std::vector<std::string>& run_names,
                                        const std::vector<std::string>& config_keys);

// Short names for run folders: the fewest trailing path components that tell each apart
// (a trailing "run", the run folder of a sweep trial, left out): "norm/trials/c000-s0".
std::vector<std::string> DistinctRunNames(const std::vector<std::string>& run_dirs);

// Mean and population standard deviation across runs at the x values every run has (runs' x
// sorted ascending; NaN values are left out of a point, which is dropped when no run has one).
struct MeanBand {
  std::vector<double> x, mean, stddev;
  std::vector<int> n;  // runs that contributed to each point
};
MeanBand MeanWithBand(const std::vector<std::vector<double>>& xs, const std::vector<std::vector<double>>& ys);

// Draws the curves once (or, with options.watch, until stopped). InvalidArgument naming a run dir
// without a readable metrics.csv or config.pbtxt, or an unknown column.
absl::Status CurvesCommand(const CurvesOptions& options, std::ostream* out);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_CURVES_H_
