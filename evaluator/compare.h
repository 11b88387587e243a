// `avdrl-evaluator compare`: several evaluation runs side by side (the paper's Figure 6). Runs
// evaluated with the same seed faced the same scenes, so differences are paired by seed.
#ifndef AVDRL_EVALUATOR_COMPARE_H_
#define AVDRL_EVALUATOR_COMPARE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "evaluator/gnuplot.h"
#include "evaluator/metrics.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

inline constexpr char kRunInfoFileName[] = "run_info.pbtxt";
inline constexpr char kEpisodesFileName[] = "episodes.csv";

// An evaluation run folder as `run` leaves it: run_info.pbtxt and episodes.csv.
struct RunResult {
  std::string dir;
  std::string label;  // RunInfo.label, or the folder's name
  proto::RunInfo info;
  std::vector<EpisodeMetrics> episodes;
};

// NotFound naming the file when the folder has no run_info.pbtxt or episodes.csv.
absl::StatusOr<RunResult> LoadRunResult(const std::string& dir);

// other - reference on the episodes whose seeds both runs have, with a t interval.
struct PairedDifference {
  Metric metric = Metric::kTtcBelow1s;
  MeanCi diff;
};
// InvalidArgument when the runs share no seed.
absl::StatusOr<std::vector<PairedDifference>> PairedDifferences(const RunResult& reference,
                                                                const RunResult& other,
                                                                double ttc_cap_s);

// Figure 6's data (one row per episode: model index, episode, seed, the four metrics with the
// minimum TTC capped) and its gnuplot commands (a 2 x 2 grid of box plots, one box per run).
std::string Figure6Csv(const std::vector<RunResult>& runs, double ttc_cap_s);
std::string Figure6Script(const std::vector<RunResult>& runs, double ttc_cap_s,
                          const std::string& data_file);
inline constexpr FigureSize kFigure6Size{1100, 860};

struct CompareOptions {
  double ttc_cap_s = kDefaultTtcCapS;
  std::vector<std::string> labels;  // overrides the runs' labels when not empty (one per run)
};

// Writes fig6 (box plots), compare_summary.csv, paired_differences.csv and index.html into
// out_dir, and the printed table into *table. The first run is the reference of the paired
// differences. REQUIRES: runs is not empty.
absl::Status WriteComparison(std::vector<RunResult> runs, const std::string& out_dir,
                             const CompareOptions& options, FigureRenderer* renderer,
                             std::string* table);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_COMPARE_H_
