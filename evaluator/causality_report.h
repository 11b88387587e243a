// The causal analyses' report (Figures 9 and 10): each analysis's samples, correlation and PAG
// files, the Graphviz figures, the summary and edge CSVs and the HTML section, written from
// evaluator/causality.h's results, apart from the analyses themselves.
#ifndef AVDRL_EVALUATOR_CAUSALITY_REPORT_H_
#define AVDRL_EVALUATOR_CAUSALITY_REPORT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "evaluator/causality.h"
#include "evaluator/html_report.h"

namespace avdrl::evaluator {

// The folder of one analysis inside the output folder: "spatial_left_right_to_middle", ...
std::string CausalFolderName(const SubtypeCausality& result);

// Writes into `dir` (created if needed), per analysis, CausalFolderName()/ with samples.csv and,
// when computed, correlation.csv (numbers only, 17 digits: `causal --corr` reads it), and when
// kOk the library's pag.csv, pag.txt, pag.dot, tests.json, and pag.svg + pag.png rendered with
// Graphviz `dot_program`; then causal_summary.csv and causal_edges.csv, and adds a "Causality"
// section to `report` whose files are at `prefix` relative to the report. Missing Graphviz is a
// warning (the figures are reported as not rendered, their .dot files stay); write failures are
// errors.
absl::Status WriteCausality(const CausalCollector& collector,
                            const std::vector<SubtypeCausality>& results, const std::string& dir,
                            const std::string& dot_program, HtmlReport* report,
                            const std::string& prefix);

// causal_summary.csv: one row per analysis: analysis, type, type_name, outcome, lane_changes,
// samples, min_samples, nodes, excluded_slots (space-separated), edges (count), ci_tests, pag
// (edge lines joined by "; "), message (quoted).
std::string CausalSummaryCsv(const std::vector<SubtypeCausality>& results);
// causal_edges.csv: one row per edge: analysis, type_name, from, edge, to ("ego", "<-o", ...).
std::string CausalEdgesCsv(const std::vector<SubtypeCausality>& results);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_CAUSALITY_REPORT_H_
