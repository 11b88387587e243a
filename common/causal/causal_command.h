// The `causal` command: ICD on a data or correlation-matrix CSV, or TS-ICD on a time-series CSV,
// writing the PAG and the CI-test log into an output folder. The evaluator's CLI
// (avdrl-evaluator causal ...) fills CausalCommandOptions from its typed flags, checks them with
// CheckCausalCommandOptions and calls RunCausal; ParseCausalCommandArgs reads an argv instead.
//
//   causal (--data X.csv | --corr R.csv --n N [--names A,B,...]) [--alpha 0.01] --out DIR
//   causal --temporal --series X.csv --window W [--alpha 0.01] --out DIR
//
// Inputs:
//   --data: a header row of node names, then one sample per row (Pearson correlation, n = rows).
//   --corr: numbers only, one matrix row per line; --n is the sample count; --names defaults to
//           X0, X1, ...
//   --series: a header row of variable names, one time step per row; nodes are NAME_t, NAME_t-1,
//           ..., ordered present first (every variable at t, then at t-1, ...), n = T - W + 1.
// Outputs in DIR (fixed formats, other tools read them):
//   pag.csv    "# " + node names separated by spaces, then the M(i, j) = mark-at-j matrix rows
//   pag.txt    one edge per line, "A o-> B"
//   pag.dot    Graphviz source with causality-lab's colours
//   pag.svg    rendered with Graphviz `dot -Tsvg`
//   tests.json algorithm, alpha, n, window (temporal), nodes, ci_tests_per_cond_size,
//              total_ci_tests, sepsets of the non-adjacent pairs ("A|C": ["B"], names in node
//              order), and every computed test in order (x, y, z, p_value, independent)
#ifndef AVDRL_COMMON_CAUSAL_CAUSAL_COMMAND_H_
#define AVDRL_COMMON_CAUSAL_CAUSAL_COMMAND_H_

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/causal/ci_test.h"
#include "common/causal/icd.h"
#include "common/causal/ts_icd.h"

namespace avdrl::causal {

inline constexpr double kDefaultAlpha = 0.01;  // the ICD/FCI and CLEANN notebooks' threshold

struct CausalCommandOptions {
  std::string data_path;            // --data
  std::string corr_path;            // --corr
  std::int64_t num_samples = 0;     // --n (with --corr)
  std::vector<std::string> names;   // --names (with --corr)
  double alpha = kDefaultAlpha;     // --alpha, independent iff p-value > alpha
  std::string out_dir;              // --out
  bool temporal = false;            // --temporal
  std::string series_path;          // --series (with --temporal)
  int window = 0;                   // --window (with --temporal), number of time slices
  std::string dot_program = "dot";  // the Graphviz binary, looked up on PATH
};

// Checks the combination of typed options (num_samples and window 0: not given): the one set of
// rules, which ParseCausalCommandArgs and the evaluator's `causal` command both apply.
// InvalidArgument naming the flag.
absl::Status CheckCausalCommandOptions(const CausalCommandOptions& options);

// One flag's value, with the message the command prints for a bad one (InvalidArgument).
absl::StatusOr<std::int64_t> ParseSampleCount(const std::string& text);  // --n: >= 1
absl::StatusOr<double> ParseAlpha(const std::string& text);              // --alpha: in (0, 1)
absl::StatusOr<int> ParseWindow(const std::string& text);                // --window: >= 2

// Parses the flags above ("--flag value" or "--flag=value"; args exclude the program and the
// "causal" sub-command) and checks their combination. InvalidArgument naming the bad flag.
absl::StatusOr<CausalCommandOptions> ParseCausalCommandArgs(const std::vector<std::string>& args);

// Reads the input, learns the PAG and writes the five files. InvalidArgument for bad input (bad
// CSV, NaN in the data, a non-square or non-symmetric correlation matrix, a singular sub-matrix, n
// too small for a conditioning set, mismatched names); NotFound when Graphviz is missing, after
// the other four files were written; Internal for write failures.
absl::Status RunCausal(const CausalCommandOptions& options);

// --- The pieces, for callers that hold matrices rather than files (e.g. attention traces) ----------

struct CausalAnalysis {
  std::string algorithm;             // "icd" or "ts-icd"
  std::vector<std::string> names;    // node names, in node order
  IcdResult result;
  std::vector<std::int64_t> tests_per_size;
  std::vector<CiRecord> tests;
  double alpha = kDefaultAlpha;
  std::int64_t num_samples = 0;
  int window = 0;  // TS-ICD only
};

// ICD on a correlation matrix (validated here). REQUIRES: names.size() == correlation.rows().
absl::StatusOr<CausalAnalysis> AnalyzeCorrelation(const Eigen::MatrixXd& correlation,
                                                  std::int64_t num_samples, double alpha,
                                                  std::vector<std::string> names,
                                                  const IcdOptions& options = {});

// TS-ICD on a series (T steps x d variables): unrolled, Pearson-correlated, n = T - window + 1.
// REQUIRES: variable_names.size() == series.cols().
absl::StatusOr<CausalAnalysis> AnalyzeTimeSeries(const Eigen::MatrixXd& series, int window,
                                                 double alpha,
                                                 const std::vector<std::string>& variable_names,
                                                 const TsIcdOptions& options = {});

// The node names of a TS-ICD window: NAME_t for every variable, then NAME_t-1, ...
std::vector<std::string> TemporalNodeNames(const std::vector<std::string>& variable_names,
                                           int window);

std::string TestsJson(const CausalAnalysis& analysis);

// Writes pag.csv, pag.txt, pag.dot and tests.json, then renders pag.svg with `dot_program`.
absl::Status WriteCausalOutputs(const CausalAnalysis& analysis, const std::string& out_dir,
                                const std::string& dot_program = "dot");

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_CAUSAL_COMMAND_H_
