// `avdrl-evaluator study`: a study of several models trained on several seeds each, with the seed
// as the unit of evidence (a claim about a training procedure is a claim about seeds, not about
// episodes). Input: evaluation folders named <model>-s<seed> (as deploy/experiments/paper.sh
// writes them), all on the same episodes, and optionally the scripted IDM ego's.
//
// Statistics (the metrics of Figure 6 and numbers.md, plus lane changes):
//   - per model and metric, the mean over seeds of the per-seed means (each over its episodes),
//     with a 95% interval over seeds: Student's t over the seed means for means; for rates and
//     ratios in [0, 1] (crash, off-road, TTC < 1 s ratio) a hierarchical bootstrap (seeds with
//     replacement, then episodes within each drawn seed; percentile interval), which stays inside
//     [0, 1];
//   - per attention model and metric, the difference to the reference model (the first, the
//     baseline) of the means over seeds, with Welch's t test over the seed means (t, Welch-
//     Satterthwaite df, two-sided p, interval); for rates and ratios the interval is the
//     hierarchical bootstrap's of the difference (inside [-1, 1]).
// Files: seed_means.csv (a row per model and seed), seed_stats.csv, seed_differences.csv,
// fig6_seeds (box plots over the pooled episodes of each model with its seed means marked, and
// the IDM ego's row), index.html; the printed table is markdown.
#ifndef AVDRL_EVALUATOR_STUDY_H_
#define AVDRL_EVALUATOR_STUDY_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "evaluator/compare.h"
#include "evaluator/gnuplot.h"
#include "evaluator/metrics.h"
#include "evaluator/stats.h"

namespace avdrl::evaluator {

// The metrics the study reports, in its order.
inline constexpr Metric kStudyMetrics[8] = {
    Metric::kTtcBelow1s, Metric::kMinTtc,    Metric::kMeanSpeed,   Metric::kDistance,
    Metric::kCrashRate,  Metric::kOffroadRate, Metric::kReturn,    Metric::kLaneChanges};

// One model: its runs, one per seed, in seed order.
struct StudyModel {
  std::string name;
  std::vector<int> seeds;
  std::vector<RunResult> runs;
};

// Splits "<model>-s<seed>" (seed: digits). InvalidArgument naming the label otherwise.
absl::StatusOr<std::pair<std::string, int>> ParseSeedLabel(const std::string& label);

// Groups runs by model, in the order models first appear; seeds sorted. InvalidArgument for a
// label that is not <model>-s<seed> or a seed given twice.
absl::StatusOr<std::vector<StudyModel>> GroupBySeed(std::vector<RunResult> runs);

// Welch's two-sample t test of mean(b) - mean(a) over the samples (seed means).
struct WelchResult {
  double diff = 0;  // mean(b) - mean(a)
  double se = 0;
  double df = 0;    // Welch-Satterthwaite
  double t = 0;     // NaN when se is 0
  double p = 0;     // two-sided; 1 when se is 0 and diff is 0, NaN when se is 0 otherwise
  double lo = 0, hi = 0;  // diff -+ t_{0.975, df} se; NaN when either sample has fewer than 2
};
WelchResult WelchTest(absl::Span<const double> a, absl::Span<const double> b,
                      double level = kConfidenceLevel);

// The hierarchical bootstrap's percentile interval of the mean over groups of the group means:
// each of `replicates` draws takes as many groups as there are, with replacement, and within each
// drawn group as many values as it has, with replacement. With `minus`, of that statistic for
// `groups` minus the same for `minus` (drawn independently). Deterministic for a seed.
// REQUIRES: groups (and minus, when given) non-empty, each group non-empty.
struct Interval {
  double lo = 0, hi = 0;
};
Interval HierarchicalBootstrap(const std::vector<std::vector<double>>& groups,
                               const std::vector<std::vector<double>>* minus, int replicates,
                               uint64_t seed, double level = kConfidenceLevel);

struct SeedStat {
  Metric metric = Metric::kReturn;
  int seeds = 0;
  double mean = 0;  // of the seed means
  double sd = 0;    // over seeds
  double lo = 0, hi = 0;
  const char* method = "t";  // "t" or "hierarchical_bootstrap"
};
struct SeedDifference {
  Metric metric = Metric::kReturn;
  WelchResult welch;
  double lo = 0, hi = 0;  // the interval reported (Welch's, or the bootstrap's for rates)
  const char* method = "welch";
};

struct StudyOptions {
  double ttc_cap_s = kDefaultTtcCapS;
  int bootstrap_replicates = 10000;
  uint64_t bootstrap_seed = 1;
  // When set: the training run folders RUNS_ROOT/<model>-s<seed> (metrics.csv), for the training
  // return of each seed (MeanTrainingReturn), its mean over seeds with a t interval, and every pair
  // of models compared by Welch's test (training_return.csv, training_differences.csv).
  std::string runs_root;
};

// The training return of a run: the mean over its PPO rows of metrics.csv's ep_return_mean100 (the
// later row of a policy version wins, as after a resume; rows before the first episode, NaN, are
// left out). Errors name the file.
absl::StatusOr<double> MeanTrainingReturn(const std::string& run_dir);

// The per-seed means of one metric (seed order).
std::vector<double> SeedMeans(const StudyModel& model, Metric m, double ttc_cap_s);
SeedStat ComputeSeedStat(const StudyModel& model, Metric m, const StudyOptions& options);
SeedDifference ComputeSeedDifference(const StudyModel& reference, const StudyModel& model, Metric m,
                                     const StudyOptions& options);

// Writes the files above into out_dir and the markdown table into *table. The first model is the
// reference. InvalidArgument when runs did not face the same episodes (seeds), or a model has
// fewer than 2 seeds.
absl::Status WriteStudy(const std::vector<StudyModel>& models, const std::optional<RunResult>& idm,
                        const std::string& out_dir, const StudyOptions& options,
                        FigureRenderer* renderer, std::string* table);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_STUDY_H_
