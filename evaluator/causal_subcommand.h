// `avdrl-evaluator causal`: causal discovery on files (common/causal's command) or on attention
// traces (evaluator/causality.h). The binary only collects the flags; everything is checked here,
// so every mistake is an error status with a message (exit status 1). docs/evaluator.md
// "Causality", docs/causal.md.
//
//   causal (--data X.csv | --corr R.csv --n N [--names A,B,...]) [--alpha 0.01] --out DIR
//   causal --temporal --series X.csv --window W [--alpha 0.01] --out DIR
//   causal --trace RUN_DIR|TRACE.pb [--head 1] [--alpha 0.01] [--correlation attention|pearson]
//          [--spatial-window-s 10] [--temporal-step-s 5] [--reversal-window-s 2] --out DIR
//   (all forms: [--dot PROGRAM], the Graphviz binary, default dot)
#ifndef AVDRL_EVALUATOR_CAUSAL_SUBCOMMAND_H_
#define AVDRL_EVALUATOR_CAUSAL_SUBCOMMAND_H_

#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include <string_view>
#include "evaluator/causality.h"

namespace avdrl::evaluator {

// The flags as typed (unset: not given); values are parsed and checked by CausalCommand.
struct CausalCommandFlags {
  // Files (common/causal/causal_command.h).
  std::optional<std::string> data, corr, n, names, series, window;
  bool temporal = false;
  // Both.
  std::optional<std::string> alpha, out, dot;
  // Traces.
  std::optional<std::string> trace, head, correlation, spatial_window_s, temporal_step_s,
      reversal_window_s;
};

// Runs the form the flags select. Files: CausalFileOptions + causal::RunCausal (their errors,
// e.g. InvalidArgument for bad input and NotFound without Graphviz), then prints the
// edge list to *out. Traces: CausalTraceCommand. InvalidArgument naming the flag for a flag of
// the other form or a malformed value.
absl::Status CausalCommand(const CausalCommandFlags& flags, std::ostream* out);

// The typed options of the file forms (causal::CausalCommandOptions), each value parsed and the
// combination checked by the library's rules (causal::CheckCausalCommandOptions).
absl::StatusOr<causal::CausalCommandOptions> CausalFileOptions(const CausalCommandFlags& flags);

struct CausalTraceCommandOptions {
  std::string trace;    // a run folder (its trace.pb) or a trace file
  std::string out_dir;  // must not be the run folder itself (its index.html is the run's report)
  CausalTraceOptions analysis;
  std::string dot_program = "dot";
};

// Reads the trace, analyses every subtype and writes WriteCausality's files plus index.html into
// out_dir; prints one line per analysis to *out (may be null). When out_dir lies inside the run
// folder and that folder has an index.html, a "Causality" section linking the report and listing
// the edges is put into the run's report (replacing an earlier one). Errors: the trace's
// (NotFound, InvalidArgument), CausalCollector::Create's, InvalidArgument when out_dir is the run
// folder, Internal for write failures.
absl::Status CausalTraceCommand(const CausalTraceCommandOptions& options, std::ostream* out);

// Markers around the section that CausalTraceCommand puts into a run's index.html.
inline constexpr char kCausalSectionBegin[] = "<!-- avdrl-causal:begin -->";
inline constexpr char kCausalSectionEnd[] = "<!-- avdrl-causal:end -->";

// Puts `section_html` between the markers into the HTML page `html`: replaces what is between
// existing markers, else inserts before "</body>". FailedPrecondition when there is neither.
absl::StatusOr<std::string> EmbedCausalSection(const std::string& html,
                                               const std::string& section_html);
// The same with any pair of markers (the interventions' section uses its own).
absl::StatusOr<std::string> EmbedMarkedSection(const std::string& html, const std::string& section_html,
                                               std::string_view begin_marker,
                                               std::string_view end_marker);

// A path made absolute and normal, without a trailing separator, resolving the links of the part
// that exists; and whether `child` lies strictly inside `parent` (both normal). The commands that
// write into a run folder (causal, intervene) use them to decide whether to link the run's report.
std::filesystem::path NormalPath(const std::filesystem::path& p);
// When `out_dir` lies inside `run_dir` and RUN_DIR/index.html exists, puts `section_html` (which
// starts with `begin_marker` and ends with `end_marker`) into that page, replacing an earlier one;
// a page without </body> is a warning. Errors: reading or writing the page.
bool IsInsidePath(const std::filesystem::path& child, const std::filesystem::path& parent);
absl::Status LinkFromRunReport(const std::filesystem::path& run_dir, const std::filesystem::path& out_dir,
                               const std::string& section_html, std::string_view begin_marker,
                               std::string_view end_marker);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_CAUSAL_SUBCOMMAND_H_
