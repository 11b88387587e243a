#include "evaluator/causal_subcommand.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <tuple>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/causal/causal_command.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/causality_report.h"
#include "evaluator/html_report.h"
#include "evaluator/trace_io.h"
#include "spdlog/spdlog.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

constexpr char kRunInfoName[] = "run_info.pbtxt";
constexpr char kIndexName[] = "index.html";

absl::StatusOr<double> ParseDouble(const std::string& flag, const std::string& text) {
  double v = 0;
  if (!absl::SimpleAtod(text, &v) || !std::isfinite(v)) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " must be a number, got '", text, "'"));
  }
  return v;
}

std::string Label(const proto::TraceHeader& h, const fs::path& run_dir) {
  proto::RunInfo info;
  std::error_code ec;
  if (fs::exists(run_dir / kRunInfoName, ec) &&
      ReadTextProtoFile((run_dir / kRunInfoName).string(), &info).ok() && !info.label().empty()) {
    return info.label();
  }
  const proto::CheckpointInfo& c = h.checkpoint();
  return absl::StrCat(c.architecture().empty() ? "model" : c.architecture(), " v",
                      c.policy_version());
}

std::string ResultText(const SubtypeCausality& r) {
  if (r.outcome != CausalOutcome::kOk) return r.message;
  const std::vector<std::string> edges = CausalEdgeLines(r);
  return edges.empty() ? std::string("no edges") : absl::StrJoin(edges, "; ");
}

// The section put into the run's report.
std::string RunReportSection(const CausalTraceOptions& o, const std::vector<SubtypeCausality>& results,
                             const std::string& href) {
  HtmlReport frag("");
  frag.Section("Causality");
  frag.Paragraph(absl::StrFormat(
      "ICD (spatial) and TS-ICD (temporal) on head %d's attention, alpha = %g, %s correlation "
      "(written by avdrl-evaluator causal; rerun it after regenerating this report).",
      o.head, o.alpha, CausalCorrelationName(o.correlation)));
  frag.Links({{"the causality report: graphs, samples, CI tests", href}});
  HtmlTable t;
  t.header = {"analysis", "lane change", "n", "edges"};
  for (const SubtypeCausality& r : results) {
    t.rows.push_back({CausalKindName(r.kind), LaneChangeTypeTitle(r.type), absl::StrCat(r.samples),
                      ResultText(r)});
  }
  frag.Table(t);
  return absl::StrCat(kCausalSectionBegin, "\n", frag.body(), kCausalSectionEnd, "\n");
}

}  // namespace

absl::StatusOr<causal::CausalCommandOptions> CausalFileOptions(const CausalCommandFlags& f) {
  causal::CausalCommandOptions o;
  o.temporal = f.temporal;
  if (f.data) o.data_path = *f.data;
  if (f.corr) o.corr_path = *f.corr;
  if (f.series) o.series_path = *f.series;
  if (f.out) o.out_dir = *f.out;
  if (f.dot) o.dot_program = *f.dot;
  if (f.names) o.names = absl::StrSplit(*f.names, ',');
  if (f.n) {
    absl::StatusOr<std::int64_t> n = causal::ParseSampleCount(*f.n);
    if (!n.ok()) return n.status();
    o.num_samples = *n;
  }
  if (f.alpha) {
    absl::StatusOr<double> a = causal::ParseAlpha(*f.alpha);
    if (!a.ok()) return a.status();
    o.alpha = *a;
  }
  if (f.window) {
    absl::StatusOr<int> w = causal::ParseWindow(*f.window);
    if (!w.ok()) return w.status();
    o.window = *w;
  }
  if (absl::Status s = causal::CheckCausalCommandOptions(o); !s.ok()) return s;
  return o;
}

fs::path NormalPath(const fs::path& p) {
  std::error_code ec;
  fs::path n = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) n = fs::absolute(p).lexically_normal();
  if (n.has_parent_path() && n.filename().empty()) n = n.parent_path();
  return n;
}

bool IsInsidePath(const fs::path& child, const fs::path& parent) {
  auto [p, c] = std::mismatch(parent.begin(), parent.end(), child.begin(), child.end());
  return p == parent.end() && c != child.end();
}

absl::Status LinkFromRunReport(const fs::path& run_dir, const fs::path& out_dir, const std::string& section_html,
                               std::string_view begin_marker, std::string_view end_marker) {
  std::error_code ec;
  const fs::path run_index = run_dir / kIndexName;
  if (!IsInsidePath(out_dir, run_dir) || !fs::exists(run_index, ec)) return absl::OkStatus();
  absl::StatusOr<std::string> html = ReadFile(run_index.string());
  if (!html.ok()) return html.status();
  absl::StatusOr<std::string> embedded = EmbedMarkedSection(*html, section_html, begin_marker, end_marker);
  if (!embedded.ok()) {
    spdlog::warn("{}: {}; not linked", run_index.string(), std::string(embedded.status().message()));
    return absl::OkStatus();
  }
  if (absl::Status st = WriteFileAtomic(run_index.string(), *embedded); !st.ok()) return st;
  spdlog::info("linked from {}", run_index.string());
  return absl::OkStatus();
}

absl::StatusOr<std::string> EmbedCausalSection(const std::string& html, const std::string& section) {
  return EmbedMarkedSection(html, section, kCausalSectionBegin, kCausalSectionEnd);
}

absl::StatusOr<std::string> EmbedMarkedSection(const std::string& html, const std::string& section,
                                               std::string_view begin_marker,
                                               std::string_view end_marker) {
  const size_t begin = html.find(begin_marker);
  if (begin != std::string::npos) {
    const size_t end = html.find(end_marker, begin);
    if (end != std::string::npos) {
      size_t stop = end + end_marker.size();
      if (stop < html.size() && html[stop] == '\n') ++stop;
      return absl::StrCat(html.substr(0, begin), section, html.substr(stop));
    }
  }
  const size_t body = html.rfind("</body>");
  if (body == std::string::npos) {
    return absl::FailedPreconditionError("the page has no </body> to put the section before");
  }
  return absl::StrCat(html.substr(0, body), section, html.substr(body));
}

absl::Status CausalTraceCommand(const CausalTraceCommandOptions& o, std::ostream* out) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out DIR is required");
  const std::string path = ResolveTracePath(o.trace);
  std::error_code ec;
  const fs::path run_dir = NormalPath(fs::is_directory(o.trace, ec) ? fs::path(o.trace)
                                                                : fs::path(path).parent_path());
  const fs::path out_dir = NormalPath(o.out_dir);
  if (out_dir == run_dir) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--out '", o.out_dir, "' is the run folder itself, whose index.html is the run's report; "
        "use a folder inside it, e.g. '", (fs::path(o.out_dir) / "causal").string(), "'"));
  }
  absl::StatusOr<std::unique_ptr<TraceReader>> reader = TraceReader::Open(path);
  if (!reader.ok()) return reader.status();
  const proto::TraceHeader& header = (*reader)->header();
  absl::StatusOr<CausalCollector> collector = CausalCollector::Create(header, o.analysis);
  if (!collector.ok()) return collector.status();
  proto::EpisodeTrace ep;
  while (true) {
    absl::StatusOr<bool> more = (*reader)->Next(&ep);
    if (!more.ok()) return more.status();
    if (!*more) break;
    collector->AddEpisode(ep);
  }
  const std::vector<SubtypeCausality> results = AnalyzeCausality(*collector);

  fs::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", o.out_dir, "': ", ec.message()));
  const std::string label = Label(header, run_dir);
  HtmlReport report(absl::StrCat("avdrl causality: ", label));
  report.Section("Trace");
  HtmlTable info;  // key/value
  const proto::CheckpointInfo& c = header.checkpoint();
  info.rows = {{"model", label},
               {"architecture", c.architecture()},
               {"checkpoint", c.source()},
               {"trace", path},
               {"episodes", absl::StrCat(collector->episodes(), " (episode k uses seed ",
                                         header.seed(), " + k)")},
               {"policy period", absl::StrCat(header.policy_dt_s(), " s")},
               {"attention head", absl::StrCat(o.analysis.head, " of ", header.attention_heads())}};
  report.Table(info);
  if (absl::Status st = WriteCausality(*collector, results, out_dir.string(), o.dot_program, &report, "");
      !st.ok()) {
    return st;
  }
  const std::string index = (out_dir / kIndexName).string();
  if (absl::Status st = WriteFileAtomic(index, report.Render()); !st.ok()) return st;

  if (out != nullptr) {
    *out << absl::StrFormat("causal: %s, %d episodes, head %d, alpha %g, %s correlation\n", label,
                            collector->episodes(), o.analysis.head, o.analysis.alpha,
                            CausalCorrelationName(o.analysis.correlation));
    for (const SubtypeCausality& r : results) {
      *out << absl::StrFormat("  %-8s %-22s n = %-6lld %s\n", CausalKindName(r.kind),
                              LaneChangeTypeName(r.type), static_cast<long long>(r.samples),
                              ResultText(r));
    }
    *out << std::flush;
  }
  // The run's own report, when the output folder is inside the run folder.
  const std::string href = fs::path(index).lexically_relative(run_dir).generic_string();
  if (absl::Status st = LinkFromRunReport(run_dir, out_dir, RunReportSection(o.analysis, results, href),
                                          kCausalSectionBegin, kCausalSectionEnd);
      !st.ok()) {
    return st;
  }
  spdlog::info("report: {}", index);
  return absl::OkStatus();
}

absl::Status CausalCommand(const CausalCommandFlags& f, std::ostream* out) {
  const std::pair<const char*, bool> file_flags[] = {
      {"--data", f.data.has_value()},     {"--corr", f.corr.has_value()},
      {"--n", f.n.has_value()},           {"--names", f.names.has_value()},
      {"--series", f.series.has_value()}, {"--window", f.window.has_value()},
      {"--temporal", f.temporal}};
  const std::pair<const char*, bool> trace_flags[] = {
      {"--head", f.head.has_value()},
      {"--correlation", f.correlation.has_value()},
      {"--spatial-window-s", f.spatial_window_s.has_value()},
      {"--temporal-step-s", f.temporal_step_s.has_value()},
      {"--reversal-window-s", f.reversal_window_s.has_value()}};
  if (f.trace.has_value()) {
    for (const auto& [flag, given] : file_flags) {
      if (given) {
        return absl::InvalidArgumentError(absl::StrCat(
            "--trace analyses a trace; ", flag, " belongs to the --data, --corr and --temporal forms"));
      }
    }
    CausalTraceCommandOptions o;
    o.trace = *f.trace;
    o.out_dir = f.out.value_or("");
    if (f.dot) o.dot_program = *f.dot;
    CausalTraceOptions& a = o.analysis;
    if (f.head && (!absl::SimpleAtoi(*f.head, &a.head) || a.head < 1)) {
      return absl::InvalidArgumentError(absl::StrCat("--head must be an integer >= 1, got '", *f.head, "'"));
    }
    if (f.alpha) {
      absl::StatusOr<double> v = ParseDouble("--alpha", *f.alpha);
      if (!v.ok()) return v.status();
      a.alpha = *v;
    }
    if (f.correlation) {
      absl::StatusOr<CausalCorrelation> c = ParseCausalCorrelation(*f.correlation);
      if (!c.ok()) return c.status();
      a.correlation = *c;
    }
    for (const auto& [flag, text, field] :
         {std::tuple<const char*, const std::optional<std::string>*, double*>{
              "--spatial-window-s", &f.spatial_window_s, &a.spatial_window_s},
          {"--temporal-step-s", &f.temporal_step_s, &a.temporal_step_s},
          {"--reversal-window-s", &f.reversal_window_s, &a.reversal_window_s}}) {
      if (!text->has_value()) continue;
      absl::StatusOr<double> v = ParseDouble(flag, **text);
      if (!v.ok()) return v.status();
      *field = *v;
    }
    return CausalTraceCommand(o, out);
  }
  for (const auto& [flag, given] : trace_flags) {
    if (given) return absl::InvalidArgumentError(absl::StrCat(flag, " needs --trace"));
  }
  absl::StatusOr<causal::CausalCommandOptions> o = CausalFileOptions(f);
  if (!o.ok()) return o.status();
  if (absl::Status st = causal::RunCausal(*o); !st.ok()) return st;
  if (out != nullptr) {
    *out << "causal: wrote pag.csv, pag.txt, pag.dot, pag.svg and tests.json into " << o->out_dir << "\n";
    absl::StatusOr<std::string> edges = ReadFile((fs::path(o->out_dir) / "pag.txt").string());
    if (edges.ok()) *out << *edges;
  }
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
