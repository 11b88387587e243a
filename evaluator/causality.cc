#include "evaluator/causality.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/causal/ci_test.h"
#include "common/causal/correlation.h"
#include "common/causal/pag_format.h"
#include "common/causal/ts_icd.h"
#include "common/util/csv.h"
#include "evaluator/gnuplot.h"
#include "evaluator/metrics.h"
#include "common/util/files.h"
#include "spdlog/spdlog.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

// Graphviz's PNG rendering of one graph (a few ms; the deadline only guards against a hang).
constexpr std::chrono::seconds kDotTimeout{60};
// Longest accepted window (s): a day, far beyond any episode, small enough to count in steps.
constexpr double kMaxWindowS = 86400;

std::string Num(double v) { return absl::StrFormat("%.10g", v); }

std::string SlotName(int slot) { return sim::kSlotNames[slot]; }

std::vector<std::string> AllSlotNames() {
  return std::vector<std::string>(std::begin(sim::kSlotNames), std::end(sim::kSlotNames));
}

std::vector<std::string> SlotNames(const std::vector<int>& slots) {
  std::vector<std::string> names;
  for (int s : slots) names.push_back(SlotName(s));
  return names;
}

std::string CsvQuote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

// Whether column `col` of the samples carries no information for the chosen correlation: no
// attention at all (CLEANN rejects sqrt(K_ii) <= kMinAttentionStd) or, for Pearson, a constant
// column. (A plain loop: GCC 12 warns falsely on Eigen's AVX-512 reductions here.)
bool Degenerate(const Eigen::MatrixXd& samples, Eigen::Index col, CausalCorrelation c) {
  const Eigen::Index n = samples.rows();
  if (n == 0) return true;
  double sum_sq = 0, lo = samples(0, col), hi = samples(0, col);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double v = samples(i, col);
    sum_sq += v * v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (c == CausalCorrelation::kAttention) return std::sqrt(sum_sq) <= causal::kMinAttentionStd;
  return lo == hi;
}

// The analysis common to both kinds. `samples` is (n x window * 7), column lag * 7 + slot.
void Analyze(const Eigen::MatrixXd& samples, int window, const CausalTraceOptions& options,
             SubtypeCausality* r) {
  const int n = static_cast<int>(samples.rows());
  r->samples = n;
  if (r->lane_changes == 0) {
    r->outcome = CausalOutcome::kNoLaneChanges;
    r->message = "no lane change of this subtype in the trace";
    return;
  }
  for (int slot = 0; slot < sim::kObsRows; ++slot) {
    bool degenerate = n == 0;
    for (int lag = 0; lag < window && !degenerate; ++lag) {
      degenerate = Degenerate(samples, lag * sim::kObsRows + slot, options.correlation);
    }
    (degenerate ? r->excluded_slots : r->slots).push_back(slot);
  }
  r->variables = SlotNames(r->slots);
  const int d = static_cast<int>(r->slots.size());
  const int nodes = d * window;
  r->min_samples = nodes + 2;
  const std::string what = r->kind == CausalKind::kSpatial
                               ? absl::StrCat(n, " steps from ", r->lane_changes, " lane changes")
                               : absl::StrCat(n, " lane changes with t-2 and t inside their episode (of ",
                                              r->lane_changes, ")");
  if (d == 0) {
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = n == 0 ? absl::StrCat("no samples (", what, ")")
                        : absl::StrCat("no slot received attention in the ", what);
    return;
  }
  if (nodes < 2) {  // one node: no pair to test, no graph to draw
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = absl::StrCat("only one slot (", r->variables[0], ") received attention in the ", what,
                              "; a graph needs two");
    return;
  }
  if (n < r->min_samples) {
    r->outcome = CausalOutcome::kTooFewSamples;
    r->message = absl::StrCat(
        "too few samples: ", what, "; ", nodes, " nodes need at least ", r->min_samples,
        " so that every CI test has n - |Z| - 3 >= 1");
    return;
  }
  Eigen::MatrixXd x(n, nodes);  // the analysed columns in node order: lag-major, slots ascending
  for (int lag = 0; lag < window; ++lag) {
    for (int k = 0; k < d; ++k) x.col(lag * d + k) = samples.col(lag * sim::kObsRows + r->slots[k]);
  }
  absl::StatusOr<Eigen::MatrixXd> corr = options.correlation == CausalCorrelation::kAttention
                                             ? causal::AttentionCorrelation(x.transpose())
                                             : causal::PearsonCorrelation(x);
  if (!corr.ok()) {
    r->outcome = CausalOutcome::kFailed;
    r->message = absl::StrCat("the correlation failed: ", corr.status().message());
    return;
  }
  r->correlation = *corr;
  absl::StatusOr<causal::CausalAnalysis> analysis;
  if (r->kind == CausalKind::kSpatial) {
    analysis = causal::AnalyzeCorrelation(*corr, n, options.alpha, r->variables);
  } else if (absl::Status st = causal::ValidateCorrelationMatrix(*corr); !st.ok()) {
    analysis = st;
  } else {
    // The samples are already unrolled windows (one per lane change), so the library's
    // AnalyzeTimeSeries, which slides a window over one long series, does not apply.
    causal::PartialCorrelationTest ci(*corr, n, options.alpha);
    absl::StatusOr<causal::IcdResult> result = causal::RunTsIcd(d, window, &ci);
    if (!result.ok()) {
      analysis = result.status();
    } else {
      causal::CausalAnalysis a;
      a.algorithm = "ts-icd";
      a.names = causal::TemporalNodeNames(r->variables, window);
      a.result = *std::move(result);
      a.tests_per_size = ci.tests_per_size();
      a.tests = ci.records();
      a.alpha = options.alpha;
      a.num_samples = n;
      a.window = window;
      analysis = std::move(a);
    }
  }
  if (!analysis.ok()) {
    r->outcome = CausalOutcome::kFailed;
    r->message = absl::StrCat(r->kind == CausalKind::kSpatial ? "ICD" : "TS-ICD", " failed: ",
                              analysis.status().message());
    return;
  }
  r->analysis = *std::move(analysis);
  r->outcome = CausalOutcome::kOk;
}

}  // namespace

const char* CausalCorrelationName(CausalCorrelation c) {
  return c == CausalCorrelation::kAttention ? "attention" : "pearson";
}

absl::StatusOr<CausalCorrelation> ParseCausalCorrelation(const std::string& text) {
  if (text == "attention") return CausalCorrelation::kAttention;
  if (text == "pearson") return CausalCorrelation::kPearson;
  return absl::InvalidArgumentError(
      absl::StrCat("--correlation must be 'attention' or 'pearson', got '", text, "'"));
}

const char* CausalKindName(CausalKind kind) {
  return kind == CausalKind::kSpatial ? "spatial" : "temporal";
}

const char* CausalOutcomeName(CausalOutcome outcome) {
  switch (outcome) {
    case CausalOutcome::kOk: return "ok";
    case CausalOutcome::kNoLaneChanges: return "no_lane_changes";
    case CausalOutcome::kTooFewSamples: return "too_few_samples";
    case CausalOutcome::kFailed: return "failed";
  }
  return "unknown";
}

CausalCollector::CausalCollector(const proto::TraceHeader& header, const CausalTraceOptions& options)
    : header_(header),
      options_(options),
      lanes_count_(header.sim().lanes_count()),
      dt_s_(header.policy_dt_s()) {
  reversal_steps_ = ReversalWindowSteps(options_.reversal_window_s, dt_s_);
  spatial_steps_ = static_cast<int>(std::lround(options_.spatial_window_s / dt_s_));
  temporal_steps_ = static_cast<int>(std::lround(options_.temporal_step_s / dt_s_));
}

absl::StatusOr<CausalCollector> CausalCollector::Create(const proto::TraceHeader& header,
                                                        const CausalTraceOptions& o) {
  const int heads = header.attention_heads();
  if (heads <= 0) {
    return absl::FailedPreconditionError(
        "the trace has no attention weights (an MLP baseline): the causal analysis needs an "
        "attention model's trace");
  }
  if (o.head < 1 || o.head > heads) {
    return absl::InvalidArgumentError(
        absl::StrCat("--head ", o.head, " is not a head of this model (heads 1..", heads, ")"));
  }
  if (!(o.alpha > 0.0 && o.alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("--alpha must be in (0, 1), got ", o.alpha));
  }
  if (!(header.policy_dt_s() > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("the trace header's policy_dt_s is ", header.policy_dt_s(), ", not positive"));
  }
  if (!(o.reversal_window_s >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--reversal-window-s must be >= 0, got ", o.reversal_window_s));
  }
  for (const auto& [flag, value] : {std::pair<const char*, double>{"--spatial-window-s", o.spatial_window_s},
                                    {"--temporal-step-s", o.temporal_step_s},
                                    {"--reversal-window-s", o.reversal_window_s}}) {
    if (!std::isfinite(value) || value > kMaxWindowS) {
      return absl::InvalidArgumentError(
          absl::StrCat(flag, " must be a number of seconds up to ", kMaxWindowS, ", got ", value));
    }
  }
  CausalCollector c(header, o);
  if (!(o.spatial_window_s > 0.0) || c.spatial_steps_ < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--spatial-window-s ", o.spatial_window_s, " is shorter than one policy step (",
        header.policy_dt_s(), " s)"));
  }
  if (!(o.temporal_step_s > 0.0) || c.temporal_steps_ < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--temporal-step-s ", o.temporal_step_s, " is shorter than one policy step (",
        header.policy_dt_s(), " s)"));
  }
  return c;
}

void CausalCollector::AddEpisode(const proto::EpisodeTrace& ep) {
  ++episodes_;
  const int T = ep.steps_size();
  steps_ += T;
  const int head = options_.head - 1;
  auto weights = [&](int t) {
    std::array<double, sim::kObsRows> w{};
    const proto::TraceStep& s = ep.steps(t);
    for (int j = 0; j < sim::kObsRows; ++j) w[j] = s.attention(head * sim::kObsRows + j);
    return w;
  };
  const std::vector<int> lanes = LaneSequence(ep);
  for (const LaneChange& c : DetectLaneChanges(lanes, lanes_count_, reversal_steps_)) {
    const int event = events_++;
    const int type = Index(c.type);
    ++lane_changes_[type];
    // Spatial: back from the point while the ego is still in the source lane (so that the slots
    // keep their meaning), at most spatial_steps_ steps.
    int first = c.step;
    while (first > 0 && first > c.step - spatial_steps_ && lanes[first - 1] == c.from_lane) --first;
    for (int t = first; t < c.step; ++t) {
      CausalSpatialSample s;
      s.event = event;
      s.episode = ep.episode();
      s.step = t;
      s.rel_time_s = (t - c.step) * dt_s_;
      s.weight = weights(t);
      spatial_[type].push_back(s);
    }
    // Temporal: the point and temporal_steps_ before and after it, all with attention (steps
    // 0..T-1; the sample after the last step has none).
    const int before = c.step - temporal_steps_, after = c.step + temporal_steps_;
    if (before < 0 || after >= T) {
      ++temporal_outside_[type];
      continue;
    }
    CausalTemporalSample s;
    s.event = event;
    s.episode = ep.episode();
    s.step = c.step;
    s.weight[0] = weights(after);
    s.weight[1] = weights(c.step);
    s.weight[2] = weights(before);
    temporal_[type].push_back(s);
  }
}

SubtypeCausality AnalyzeSpatialCausality(const CausalCollector& collector, LaneChangeType type) {
  SubtypeCausality r;
  r.kind = CausalKind::kSpatial;
  r.type = type;
  r.lane_changes = collector.LaneChanges(type);
  const std::vector<CausalSpatialSample>& s = collector.spatial(type);
  Eigen::MatrixXd samples(static_cast<Eigen::Index>(s.size()), sim::kObsRows);
  for (size_t i = 0; i < s.size(); ++i) {
    for (int j = 0; j < sim::kObsRows; ++j) samples(static_cast<Eigen::Index>(i), j) = s[i].weight[j];
  }
  Analyze(samples, 1, collector.options(), &r);
  return r;
}

SubtypeCausality AnalyzeTemporalCausality(const CausalCollector& collector, LaneChangeType type) {
  SubtypeCausality r;
  r.kind = CausalKind::kTemporal;
  r.type = type;
  r.lane_changes = collector.LaneChanges(type);
  const std::vector<CausalTemporalSample>& s = collector.temporal(type);
  Eigen::MatrixXd samples(static_cast<Eigen::Index>(s.size()), kCausalTemporalWindow * sim::kObsRows);
  for (size_t i = 0; i < s.size(); ++i) {
    for (int lag = 0; lag < kCausalTemporalWindow; ++lag) {
      for (int j = 0; j < sim::kObsRows; ++j) {
        samples(static_cast<Eigen::Index>(i), lag * sim::kObsRows + j) = s[i].weight[lag][j];
      }
    }
  }
  Analyze(samples, kCausalTemporalWindow, collector.options(), &r);
  return r;
}

std::vector<SubtypeCausality> AnalyzeCausality(const CausalCollector& collector) {
  std::vector<SubtypeCausality> out;
  for (LaneChangeType t : kAllLaneChangeTypes) out.push_back(AnalyzeSpatialCausality(collector, t));
  for (LaneChangeType t : kAllLaneChangeTypes) out.push_back(AnalyzeTemporalCausality(collector, t));
  return out;
}

std::string CausalFolderName(const SubtypeCausality& r) {
  return absl::StrCat(CausalKindName(r.kind), "_", LaneChangeTypeName(r.type));
}

std::vector<std::string> CausalEdgeLines(const SubtypeCausality& r) {
  if (!r.analysis) return {};
  return causal::PagEdgeLines(r.analysis->result.pag, r.analysis->names);
}

std::string CausalSummaryCsv(const std::vector<SubtypeCausality>& results) {
  std::string out =
      "analysis,type,type_name,outcome,lane_changes,samples,min_samples,nodes,excluded_slots,edges,"
      "ci_tests,pag,message\n";
  for (const SubtypeCausality& r : results) {
    const std::vector<std::string> edges = CausalEdgeLines(r);
    int64_t tests = 0;
    if (r.analysis) {
      for (int64_t c : r.analysis->tests_per_size) tests += c;
    }
    const int window = r.kind == CausalKind::kSpatial ? 1 : kCausalTemporalWindow;
    absl::StrAppend(&out, CausalKindName(r.kind), ",", static_cast<int>(r.type), ",",
                    LaneChangeTypeName(r.type), ",", CausalOutcomeName(r.outcome), ",",
                    r.lane_changes, ",", r.samples, ",", r.min_samples, ",",
                    r.slots.size() * window, ",",
                    absl::StrJoin(SlotNames(r.excluded_slots), " "), ",", edges.size(), ",", tests,
                    ",", CsvQuote(absl::StrJoin(edges, "; ")), ",", CsvQuote(r.message), "\n");
  }
  return out;
}

std::string CausalEdgesCsv(const std::vector<SubtypeCausality>& results) {
  std::string out = "analysis,type_name,from,edge,to\n";
  for (const SubtypeCausality& r : results) {
    if (!r.analysis) continue;
    const causal::Pag& pag = r.analysis->result.pag;
    const std::vector<std::string>& names = r.analysis->names;
    for (int i = 0; i < pag.num_nodes(); ++i) {
      for (int j = i + 1; j < pag.num_nodes(); ++j) {
        if (!pag.Adjacent(i, j)) continue;
        absl::StrAppend(&out, CausalKindName(r.kind), ",", LaneChangeTypeName(r.type), ",",
                        names[i], ",", causal::EdgeSymbol(pag.MarkAt(j, i), pag.MarkAt(i, j)), ",",
                        names[j], "\n");
      }
    }
  }
  return out;
}

// ---- Output -------------------------------------------------------------------------------------

namespace {

absl::Status Write(const fs::path& dir, const std::string& name, const std::string& text) {
  return WriteFileAtomic((dir / name).string(), text);
}

std::string SamplesCsv(const CausalCollector& c, const SubtypeCausality& r) {
  std::string out;
  if (r.kind == CausalKind::kSpatial) {
    out = absl::StrCat("event,episode,step,rel_time_s,", absl::StrJoin(AllSlotNames(), ","), "\n");
    for (const CausalSpatialSample& s : c.spatial(r.type)) {
      absl::StrAppend(&out, s.event, ",", s.episode, ",", s.step, ",", Num(s.rel_time_s));
      for (double w : s.weight) absl::StrAppend(&out, ",", FormatDouble17(w));
      out += "\n";
    }
    return out;
  }
  out = absl::StrCat(
      "event,episode,step,",
      absl::StrJoin(causal::TemporalNodeNames(AllSlotNames(), kCausalTemporalWindow), ","), "\n");
  for (const CausalTemporalSample& s : c.temporal(r.type)) {
    absl::StrAppend(&out, s.event, ",", s.episode, ",", s.step);
    for (const auto& slice : s.weight) {
      for (double w : slice) absl::StrAppend(&out, ",", FormatDouble17(w));
    }
    out += "\n";
  }
  return out;
}

std::string MatrixCsv(const Eigen::MatrixXd& m) {
  std::string out;
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      absl::StrAppend(&out, j == 0 ? "" : ",", FormatDouble17(m(i, j)));
    }
    out += "\n";
  }
  return out;
}

struct Rendered {
  bool svg = false;
  bool png = false;
  std::string error;
};

// The library's five files, then the PNG beside the SVG.
absl::StatusOr<Rendered> WriteGraph(const SubtypeCausality& r, const fs::path& folder,
                                    const std::string& dot_program) {
  Rendered out;
  const absl::Status st = causal::WriteCausalOutputs(*r.analysis, folder.string(), dot_program);
  if (absl::IsNotFound(st)) {  // Graphviz missing: the other four files are written
    out.error = std::string(st.message());
    return out;
  }
  if (!st.ok()) return st;
  out.svg = true;
  std::string output;
  const absl::Status png =
      RunProcess({dot_program, "-Tpng", "pag.dot", "-o", "pag.png"}, folder.string(),
                 kDotTimeout, &output);
  if (png.ok()) {
    out.png = true;
  } else {
    spdlog::warn("{}: no PNG: {}", folder.string(), std::string(png.message()));
  }
  return out;
}

std::string Title(const SubtypeCausality& r) {
  return absl::StrCat(r.kind == CausalKind::kSpatial ? "Spatial ICD, " : "Temporal TS-ICD, ",
                      LaneChangeTypeTitle(r.type));
}

void AddGraphFigure(const SubtypeCausality& r, const Rendered& rendered, const std::string& href,
                    HtmlReport* report) {
  const std::string base = HtmlEscape(href);
  std::string html = "<figure>\n";
  if (rendered.svg) {
    absl::StrAppend(&html, "<a href=\"", base, "pag.svg\"><img src=\"", base, "pag.svg\" alt=\"",
                    HtmlEscape(Title(r)), "\"></a>\n");
  } else {
    absl::StrAppend(&html, "<div class=\"missing\">The graph was not rendered: ",
                    HtmlEscape(rendered.error), "</div>\n");
  }
  const std::vector<std::string> edges = CausalEdgeLines(r);
  absl::StrAppend(&html, "<figcaption><b>", HtmlEscape(Title(r)), ".</b> n = ", r.samples,
                  r.kind == CausalKind::kSpatial ? " steps" : " lane changes", ", ",
                  r.analysis->names.size(), " nodes",
                  r.excluded_slots.empty()
                      ? std::string()
                      : absl::StrCat(" (left out, no attention: ",
                                     HtmlEscape(absl::StrJoin(SlotNames(r.excluded_slots), ", ")),
                                     ")"),
                  ", ", edges.size(), edges.size() == 1 ? " edge" : " edges",
                  edges.empty() ? "." : ": ", HtmlEscape(absl::StrJoin(edges, "; ")),
                  "<div class=\"files\">");
  if (rendered.svg) absl::StrAppend(&html, "<a href=\"", base, "pag.svg\">SVG</a>");
  if (rendered.png) absl::StrAppend(&html, "<a href=\"", base, "pag.png\">PNG</a>");
  for (const char* f : {"pag.dot", "pag.csv", "pag.txt", "tests.json", "samples.csv", "correlation.csv"}) {
    absl::StrAppend(&html, "<a href=\"", base, f, "\">", f, "</a>");
  }
  html += "</div></figcaption>\n</figure>";
  report->Html(html);
}

HtmlTable ResultTable(const std::vector<SubtypeCausality>& results, CausalKind kind) {
  HtmlTable t;
  t.header = {"lane change", "lane changes", "n", "nodes", "left out (no attention)", "result"};
  for (const SubtypeCausality& r : results) {
    if (r.kind != kind) continue;
    const int window = kind == CausalKind::kSpatial ? 1 : kCausalTemporalWindow;
    const std::vector<std::string> edges = CausalEdgeLines(r);
    t.rows.push_back({LaneChangeTypeTitle(r.type), absl::StrCat(r.lane_changes),
                      absl::StrCat(r.samples),
                      r.slots.empty() ? "" : absl::StrCat(r.slots.size() * window),
                      absl::StrJoin(SlotNames(r.excluded_slots), ", "),
                      r.outcome == CausalOutcome::kOk
                          ? (edges.empty() ? "no edges" : absl::StrJoin(edges, "; "))
                          : r.message});
  }
  return t;
}

}  // namespace

absl::Status WriteCausality(const CausalCollector& c, const std::vector<SubtypeCausality>& results,
                            const std::string& dir, const std::string& dot_program,
                            HtmlReport* report, const std::string& prefix) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", dir, "': ", ec.message()));
  const CausalTraceOptions& o = c.options();

  report->Section("Causality");
  report->Paragraph(absl::StrFormat(
      "Partial ancestral graphs (PAGs) learned from head %d's attention weights over the 7 "
      "observation slots, per lane-change subtype (the paper's section IV-C): ICD for the spatial "
      "graphs, TS-ICD for the temporal ones (causality-lab's algorithms, common/causal). CI tests: "
      "partial correlation with Fisher's z, independent iff p > %g, on the %s.",
      o.head, o.alpha,
      o.correlation == CausalCorrelation::kAttention
          ? "correlation of the attention matrix A (nodes x samples), K = A A^T, "
            "rho_ij = K_ij / sqrt(K_ii K_jj), as the paper defines it"
          : "Pearson correlation of the samples (a sensitivity check; the paper uses K = A A^T)"));
  report->Paragraph(
      "Edge marks: > arrowhead, - tail, o circle (not determined by the data). A --> B: A causes B "
      "(is its ancestor); A <-> B: neither causes the other (a latent common cause); A o-> B: B "
      "does not cause A. Colours as causality-lab draws them: o-o red, o-> green, <-> blue, "
      "--> black, --- blueviolet. Slots are relative to the ego's lane at each step (left = lane "
      "index - 1); a slot that got no attention in a subtype's samples (e.g. the right slots "
      "before a left change from the rightmost lane) has no correlation and is left out.");
  HtmlTable counts;
  counts.caption = absl::StrFormat(
      "Lane changes over %d episodes (%lld steps; a change reversed within %g s counts as none) "
      "and the samples of each analysis",
      c.episodes(), static_cast<long long>(c.steps()), o.reversal_window_s);
  counts.header = {"lane change", "lane changes", "spatial samples (steps)",
                   "temporal samples (lane changes)", "temporal: t-2 or t outside the episode"};
  for (LaneChangeType type : kAllLaneChangeTypes) {
    counts.rows.push_back({LaneChangeTypeTitle(type), absl::StrCat(c.LaneChanges(type)),
                           absl::StrCat(c.spatial(type).size()),
                           absl::StrCat(c.temporal(type).size()),
                           absl::StrCat(c.TemporalOutside(type))});
  }
  report->Table(counts);

  bool warned = false;
  for (CausalKind kind : {CausalKind::kSpatial, CausalKind::kTemporal}) {
    if (kind == CausalKind::kSpatial) {
      report->Subsection("Spatial causality (Figure 9)");
      report->Paragraph(absl::StrFormat(
          "ICD over the 7 slots. Samples: every step in the %g s (%d steps) before each "
          "lane-change point while the ego is still in the source lane, pooled over the "
          "subtype's lane changes; n is the number of steps.",
          o.spatial_window_s, c.spatial_window_steps()));
    } else {
      report->Subsection("Temporal causality (Figure 10)");
      report->Paragraph(absl::StrFormat(
          "TS-ICD with a window of 3 time slices: t-2 = %g s (%d steps) before the lane-change "
          "point, t-1 = the point (the first step in the new lane), t = %g s after it. Each lane "
          "change whose three steps lie inside its episode is one sample (n = lane changes); "
          "nodes are SLOT_t, SLOT_t-1, SLOT_t-2, with past o-> future background knowledge. A "
          "slot empty at any of the three times (e.g. the left slots after a change into the "
          "leftmost lane) is left out, since TS-ICD needs the same variables in every slice.",
          o.temporal_step_s, c.temporal_step_steps(), o.temporal_step_s));
    }
    report->Table(ResultTable(results, kind));
    for (const SubtypeCausality& r : results) {
      if (r.kind != kind) continue;
      const std::string name = CausalFolderName(r);
      const fs::path folder = fs::path(dir) / name;
      if (r.outcome != CausalOutcome::kNoLaneChanges) {
        fs::create_directories(folder, ec);
        if (ec) {
          return absl::InternalError(
              absl::StrCat("cannot create '", folder.string(), "': ", ec.message()));
        }
        if (absl::Status st = Write(folder, "samples.csv", SamplesCsv(c, r)); !st.ok()) return st;
        if (r.correlation.size() > 0) {
          const absl::Status st = Write(folder, "correlation.csv", MatrixCsv(r.correlation));
          if (!st.ok()) return st;
        }
      }
      if (r.outcome != CausalOutcome::kOk) {
        report->Html(absl::StrCat("<div class=\"missing\"><b>", HtmlEscape(Title(r)), ":</b> ",
                                  HtmlEscape(r.message), "</div>"));
        continue;
      }
      absl::StatusOr<Rendered> rendered = WriteGraph(r, folder, dot_program);
      if (!rendered.ok()) return rendered.status();
      if (!rendered->svg && !warned) {
        spdlog::warn("Graphviz ('{}') not found: the graphs are left as pag.dot files", dot_program);
        warned = true;
      }
      AddGraphFigure(r, *rendered, absl::StrCat(prefix, name, "/"), report);
    }
  }
  if (absl::Status st = Write(dir, "causal_summary.csv", CausalSummaryCsv(results)); !st.ok()) return st;
  if (absl::Status st = Write(dir, "causal_edges.csv", CausalEdgesCsv(results)); !st.ok()) return st;
  report->Links({{"causal_summary.csv: one row per analysis", prefix + "causal_summary.csv"},
                 {"causal_edges.csv: one row per edge", prefix + "causal_edges.csv"}});
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
