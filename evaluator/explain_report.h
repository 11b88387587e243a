// The explainability report (Figures 7 and 8, head summaries): the CSV files, gnuplot figures
// and HTML section written from an Explainer's analyses (evaluator/explain.h), apart from the
// analyses themselves.
#ifndef AVDRL_EVALUATOR_EXPLAIN_REPORT_H_
#define AVDRL_EVALUATOR_EXPLAIN_REPORT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "evaluator/explain.h"
#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"

namespace avdrl::evaluator {

// Writes the analyses' CSV files and figures into `dir` (created if needed) and adds a section
// for them to `report`, whose files are at `prefix` relative to the report. The lane changes are
// always written; the attention analyses only when the trace has attention weights.
absl::Status WriteExplainability(const Explainer& explainer, const std::string& dir,
                                 FigureRenderer* renderer, HtmlReport* report,
                                 const std::string& prefix);

// Lane changes as CSV (lane_changes.csv): event, episode, seed, step, time_s, from_lane, to_lane,
// type (the LaneChangeType number), left, censored, spatial_points.
std::string LaneChangesCsv(const std::vector<LaneChangeEvent>& events);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_EXPLAIN_REPORT_H_
