#include "evaluator/causality_report.h"

#include <chrono>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/causal/pag_format.h"
#include "common/causal/ts_icd.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "evaluator/gnuplot.h"
#include "spdlog/spdlog.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

// Graphviz's PNG rendering of one graph (a few ms; the deadline only guards against a hang).
constexpr std::chrono::seconds kDotTimeout{60};

std::string Num(double v) { return absl::StrFormat("%.10g", v); }

std::vector<std::string> AllSlotNames() {
  return std::vector<std::string>(std::begin(sim::kSlotNames), std::end(sim::kSlotNames));
}

std::string CsvQuote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

std::string CausalFolderName(const SubtypeCausality& r) {
  return absl::StrCat(CausalKindName(r.kind), "_", LaneChangeTypeName(r.type));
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
                    absl::StrJoin(CausalSlotNames(r.excluded_slots), " "), ",", edges.size(), ",", tests,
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
                                     HtmlEscape(absl::StrJoin(CausalSlotNames(r.excluded_slots), ", ")),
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
                      absl::StrJoin(CausalSlotNames(r.excluded_slots), ", "),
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
