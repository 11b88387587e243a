#include "evaluator/compare.h"

#include <filesystem>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/html_report.h"
#include "google/protobuf/util/message_differencer.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

std::string Num(double v) { return absl::StrFormat("%.10g", v); }
std::string Cell(double v) { return std::isfinite(v) ? absl::StrFormat("%.4g", v) : std::string("n/a"); }
std::string Interval(const MeanCi& c) {
  return absl::StrCat("[", Cell(c.lo), ", ", Cell(c.hi), "]");
}

}  // namespace

absl::StatusOr<RunResult> LoadRunResult(const std::string& dir) {
  RunResult r;
  r.dir = dir;
  const std::filesystem::path d(dir);
  const std::string info_path = (d / kRunInfoFileName).string();
  const std::string episodes_path = (d / kEpisodesFileName).string();
  std::error_code ec;
  if (!std::filesystem::is_directory(d, ec)) {
    return absl::NotFoundError(absl::StrCat("'", dir, "' is not an evaluation folder (no such folder)"));
  }
  for (const std::string& p : {info_path, episodes_path}) {
    if (!std::filesystem::exists(p, ec)) {
      return absl::NotFoundError(absl::StrCat("'", dir, "' is not an evaluation folder: no ",
                                              std::filesystem::path(p).filename().string(),
                                              " (written by avdrl-evaluator run)"));
    }
  }
  if (absl::Status st = ReadTextProtoFile(info_path, &r.info); !st.ok()) return st;
  absl::StatusOr<std::vector<EpisodeMetrics>> eps = ReadEpisodesCsv(episodes_path);
  if (!eps.ok()) return eps.status();
  r.episodes = std::move(*eps);
  r.label = r.info.label().empty() ? d.filename().string() : r.info.label();
  if (r.label.empty()) r.label = dir;
  return r;
}

absl::StatusOr<std::vector<PairedDifference>> PairedDifferences(const RunResult& ref,
                                                                const RunResult& other,
                                                                double ttc_cap_s) {
  std::map<uint64_t, const EpisodeMetrics*> by_seed;
  for (const EpisodeMetrics& e : ref.episodes) by_seed[e.seed] = &e;
  std::vector<std::pair<const EpisodeMetrics*, const EpisodeMetrics*>> pairs;
  for (const EpisodeMetrics& e : other.episodes) {
    auto it = by_seed.find(e.seed);
    if (it != by_seed.end()) pairs.emplace_back(it->second, &e);
  }
  if (pairs.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("runs '", ref.dir, "' and '", other.dir,
                                                   "' share no episode seed: evaluate them with the "
                                                   "same --seed to compare them"));
  }
  std::vector<PairedDifference> out;
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    std::vector<double> d;
    for (const auto& [a, b] : pairs) d.push_back(MetricValue(*b, m, ttc_cap_s) - MetricValue(*a, m, ttc_cap_s));
    out.push_back(PairedDifference{m, MeanConfidenceInterval(d)});
  }
  return out;
}

std::string Figure6Csv(const std::vector<RunResult>& runs, double cap) {
  std::string csv = "model,episode,seed";
  for (Metric m : kFigure6Metrics) absl::StrAppend(&csv, ",", MetricName(m));
  csv += "\n";
  for (size_t i = 0; i < runs.size(); ++i) {
    for (const EpisodeMetrics& e : runs[i].episodes) {
      absl::StrAppend(&csv, i, ",", e.episode, ",", e.seed);
      for (Metric m : kFigure6Metrics) absl::StrAppend(&csv, ",", Num(MetricValue(e, m, cap)));
      csv += "\n";
    }
  }
  return csv;
}

std::string Figure6Script(const std::vector<RunResult>& runs, double cap,
                          const std::string& data_file) {
  std::string xtics = "set xtics (";
  for (size_t i = 0; i < runs.size(); ++i) {
    absl::StrAppend(&xtics, i ? ", " : "", GnuplotQuote(runs[i].label), " ", i);
  }
  xtics += ")\n";
  const int M = static_cast<int>(runs.size());
  std::string gp = absl::StrCat(
      "reset\nset datafile separator ','\nset datafile columnheaders\n",
      "set style fill solid 0.4 border -1\nset style data boxplot\n",
      "set style boxplot outliers pointtype 7\nset pointsize 0.5\nset boxwidth 0.5\n",
      "set grid ytics lc rgb '#dddddd'\nunset key\n", xtics,
      absl::StrFormat("set xrange [-0.6:%f]\n", M - 0.4), "set multiplot layout 2,2 title ",
      GnuplotQuote(absl::StrCat("Driving metrics per episode, same seeds (",
                                runs.empty() ? 0 : runs[0].episodes.size(), " episodes per model)")),
      "\n");
  for (int p = 0; p < 4; ++p) {
    const Metric m = kFigure6Metrics[p];
    std::string title = MetricTitle(m);
    if (m == Metric::kMinTtc) title = absl::StrFormat("minimum TTC (s), capped at %g s", cap);
    absl::StrAppend(&gp, "set title ", GnuplotQuote(title), "\nset ylabel ", GnuplotQuote(title),
                    "\nplot for [i=0:", M - 1, "] ", GnuplotQuote(data_file),
                    " using (i):(column(1)==i ? column(", 4 + p, ") : NaN) lc i+1\n");
  }
  gp += "unset multiplot\n";
  return gp;
}

absl::Status WriteComparison(std::vector<RunResult> runs, const std::string& out_dir,
                             const CompareOptions& options, FigureRenderer* renderer,
                             std::string* table) {
  if (!options.labels.empty()) {
    if (options.labels.size() != runs.size()) {
      return absl::InvalidArgumentError(absl::StrCat("--labels has ", options.labels.size(),
                                                     " names for ", runs.size(), " runs"));
    }
    for (size_t i = 0; i < runs.size(); ++i) runs[i].label = options.labels[i];
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", out_dir, "': ", ec.message()));
  const double cap = options.ttc_cap_s;
  auto write = [&](const std::string& name, const std::string& text) {
    return WriteFileAtomic((std::filesystem::path(out_dir) / name).string(), text);
  };

  // Warnings: runs that did not face the same scenes.
  std::vector<std::string> warnings;
  for (size_t i = 1; i < runs.size(); ++i) {
    if (!google::protobuf::util::MessageDifferencer::Equals(runs[0].info.sim(), runs[i].info.sim())) {
      warnings.push_back(absl::StrCat("'", runs[i].label, "' was evaluated in another simulator "
                                      "configuration than '", runs[0].label, "'"));
    }
    if (runs[i].info.stochastic() != runs[0].info.stochastic()) {
      warnings.push_back(absl::StrCat("'", runs[i].label, "' and '", runs[0].label,
                                      "' differ in --stochastic"));
    }
  }

  // Summaries.
  std::string summary_csv = "model,label,metric,n,mean,sd,ci_low,ci_high\n";
  std::vector<Summary> summaries;
  for (size_t i = 0; i < runs.size(); ++i) {
    summaries.push_back(Summarise(runs[i].episodes, cap));
    for (int k = 0; k < kNumMetrics; ++k) {
      const MeanCi& c = summaries.back().metric[k];
      absl::StrAppend(&summary_csv, i, ",", runs[i].label, ",", MetricName(static_cast<Metric>(k)),
                      ",", c.n, ",", Num(c.mean), ",", Num(c.sd), ",", Num(c.lo), ",", Num(c.hi), "\n");
    }
  }
  if (absl::Status st = write("compare_summary.csv", summary_csv); !st.ok()) return st;

  // Paired differences against the first run.
  std::string paired_csv = "model,label,reference,metric,n,mean_diff,ci_low,ci_high\n";
  std::vector<std::vector<PairedDifference>> diffs(runs.size());
  for (size_t i = 1; i < runs.size(); ++i) {
    absl::StatusOr<std::vector<PairedDifference>> d = PairedDifferences(runs[0], runs[i], cap);
    if (!d.ok()) return d.status();
    diffs[i] = std::move(*d);
    for (const PairedDifference& p : diffs[i]) {
      absl::StrAppend(&paired_csv, i, ",", runs[i].label, ",", runs[0].label, ",", MetricName(p.metric),
                      ",", p.diff.n, ",", Num(p.diff.mean), ",", Num(p.diff.lo), ",", Num(p.diff.hi), "\n");
    }
  }
  if (absl::Status st = write("paired_differences.csv", paired_csv); !st.ok()) return st;

  // Figure 6.
  if (absl::Status st = write("fig6_metrics.csv", Figure6Csv(runs, cap)); !st.ok()) return st;
  const std::string gp = Figure6Script(runs, cap, "fig6_metrics.csv");
  Figure fig;
  fig.name = "fig6";
  fig.title = "Figure 6: models on the driving metrics";
  fig.caption = "Box plots over the episodes of each model: TTC < 1 s ratio, minimum TTC, average "
                "speed and distance travelled (boxes: quartiles, whiskers: 1.5 IQR, dots: outliers).";
  fig.data_files = {"fig6_metrics.csv"};
  (void)renderer->Render(out_dir, gp, kFigure6Size, &fig);

  // Tables: printed and HTML.
  HtmlReport report("avdrl evaluation: model comparison");
  for (const std::string& w : warnings) {
    report.Html(absl::StrCat("<div class=\"missing\">Warning: ", HtmlEscape(w), "</div>"));
  }
  HtmlTable runs_table;
  runs_table.caption = "Models";
  runs_table.header = {"model", "architecture", "policy version", "env steps", "episodes", "seed", "folder"};
  for (const RunResult& r : runs) {
    runs_table.rows.push_back({r.label, r.info.checkpoint().architecture(),
                               absl::StrCat(r.info.checkpoint().policy_version()),
                               absl::StrCat(r.info.checkpoint().env_steps()),
                               absl::StrCat(r.episodes.size()), absl::StrCat(r.info.seed()), r.dir});
  }
  report.Section("Models");
  report.Table(runs_table);
  std::vector<std::pair<std::string, std::string>> run_links;
  for (const RunResult& r : runs) {
    std::error_code rel_ec;
    const fs::path rel = fs::relative(fs::absolute(fs::path(r.dir) / "index.html", rel_ec),
                                      fs::absolute(out_dir, rel_ec), rel_ec);
    if (!rel_ec && fs::exists(fs::path(r.dir) / "index.html", rel_ec)) {
      run_links.push_back({absl::StrCat(r.label, ": its own report"), rel.string()});
    }
  }
  if (!run_links.empty()) report.Links(run_links);
  report.Section("Driving metrics (Fig. 6)");
  report.AddFigure(fig);
  HtmlTable means;
  means.caption = absl::StrFormat("Means with 95%% intervals (t for means, logit-t for the TTC < 1 s ratio, Wilson for rates); minimum "
                                  "TTC capped at %g s", cap);
  means.header = {"metric"};
  for (const RunResult& r : runs) means.header.push_back(r.label);
  std::string printed = absl::StrFormat("%-28s", "metric");
  for (const RunResult& r : runs) absl::StrAppendFormat(&printed, " %30s", r.label.substr(0, 30));
  printed += "\n";
  for (int k = 0; k < kNumMetrics; ++k) {
    const Metric m = static_cast<Metric>(k);
    std::vector<std::string> row = {MetricTitle(m)};
    absl::StrAppendFormat(&printed, "%-28s", MetricTitle(m));
    for (const Summary& s : summaries) {
      row.push_back(absl::StrCat(Cell(s.metric[k].mean), " ", Interval(s.metric[k])));
      absl::StrAppendFormat(&printed, " %30s", absl::StrCat(Cell(s.metric[k].mean), " ", Interval(s.metric[k])));
    }
    printed += "\n";
    means.rows.push_back(std::move(row));
  }
  report.Table(means);
  if (runs.size() > 1) {
    report.Section(absl::StrCat("Paired differences against ", runs[0].label));
    report.Paragraph("Per seed, the model's metric minus the reference's on the same scene; mean "
                     "and 95% t interval. An interval that excludes 0 is a difference the seeds "
                     "support.");
    HtmlTable paired;
    paired.header = {"metric"};
    for (size_t i = 1; i < runs.size(); ++i) paired.header.push_back(absl::StrCat(runs[i].label, " - ", runs[0].label));
    absl::StrAppendFormat(&printed, "\npaired differences against %s (same seeds):\n", runs[0].label);
    for (int k = 0; k < kNumMetrics; ++k) {
      std::vector<std::string> row = {MetricTitle(static_cast<Metric>(k))};
      absl::StrAppendFormat(&printed, "%-28s", MetricTitle(static_cast<Metric>(k)));
      for (size_t i = 1; i < runs.size(); ++i) {
        const MeanCi& d = diffs[i][k].diff;
        const std::string cell = absl::StrCat(Cell(d.mean), " ", Interval(d), " n=", d.n);
        row.push_back(cell);
        absl::StrAppendFormat(&printed, " %30s", cell);
      }
      printed += "\n";
      paired.rows.push_back(std::move(row));
    }
    report.Table(paired);
  }
  report.Section("Files");
  report.Links({{"compare_summary.csv", "compare_summary.csv"},
                {"paired_differences.csv", "paired_differences.csv"},
                {"fig6_metrics.csv", "fig6_metrics.csv"}});
  for (const std::string& w : warnings) absl::StrAppend(&printed, "warning: ", w, "\n");
  *table = std::move(printed);
  return write("index.html", report.Render());
}

}  // namespace avdrl::evaluator
