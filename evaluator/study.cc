#include "evaluator/study.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "evaluator/html_report.h"

namespace avdrl::evaluator {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool BoundedMetric(Metric m) { return IsRate(m) || IsRatio(m); }

double Mean(absl::Span<const double> x) {
  double s = 0;
  for (double v : x) s += v;
  return x.empty() ? kNaN : s / static_cast<double>(x.size());
}

double Variance(absl::Span<const double> x) {
  if (x.size() < 2) return kNaN;
  const double m = Mean(x);
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return s / static_cast<double>(x.size() - 1);
}

std::vector<std::vector<double>> EpisodeValues(const StudyModel& model, Metric m, double cap) {
  std::vector<std::vector<double>> groups;
  for (const RunResult& r : model.runs) {
    std::vector<double> v;
    for (const EpisodeMetrics& e : r.episodes) v.push_back(MetricValue(e, m, cap));
    groups.push_back(std::move(v));
  }
  return groups;
}

std::string Num(double v, int digits = 4) {
  if (std::isnan(v)) return "-";
  return absl::StrFormat("%.*g", digits, v);
}

}  // namespace

absl::StatusOr<std::pair<std::string, int>> ParseSeedLabel(const std::string& label) {
  const size_t at = label.rfind("-s");
  if (at == std::string::npos || at == 0 || at + 2 >= label.size() ||
      !std::all_of(label.begin() + at + 2, label.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
      label.size() - at - 2 > 9) {
    return absl::InvalidArgumentError(
        absl::StrCat("run '", label, "' is not named <model>-s<seed> (e.g. attention2-s3)"));
  }
  return std::make_pair(label.substr(0, at), std::stoi(label.substr(at + 2)));
}

absl::StatusOr<std::vector<StudyModel>> GroupBySeed(std::vector<RunResult> runs) {
  std::vector<StudyModel> models;
  std::map<std::string, size_t> index;
  for (RunResult& r : runs) {
    absl::StatusOr<std::pair<std::string, int>> p = ParseSeedLabel(r.label);
    if (!p.ok()) return p.status();
    auto [it, fresh] = index.emplace(p->first, models.size());
    if (fresh) models.push_back(StudyModel{p->first, {}, {}});
    StudyModel& m = models[it->second];
    if (std::find(m.seeds.begin(), m.seeds.end(), p->second) != m.seeds.end()) {
      return absl::InvalidArgumentError(absl::StrCat("seed ", p->second, " of '", p->first, "' is given twice"));
    }
    m.seeds.push_back(p->second);
    m.runs.push_back(std::move(r));
  }
  for (StudyModel& m : models) {
    std::vector<size_t> order(m.seeds.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return m.seeds[a] < m.seeds[b]; });
    StudyModel sorted{m.name, {}, {}};
    for (size_t i : order) {
      sorted.seeds.push_back(m.seeds[i]);
      sorted.runs.push_back(std::move(m.runs[i]));
    }
    m = std::move(sorted);
  }
  return models;
}

WelchResult WelchTest(absl::Span<const double> a, absl::Span<const double> b, double level) {
  WelchResult w;
  w.diff = Mean(b) - Mean(a);
  w.lo = w.hi = w.t = w.p = w.df = w.se = kNaN;
  if (a.size() < 2 || b.size() < 2) return w;
  const double qa = Variance(a) / static_cast<double>(a.size());
  const double qb = Variance(b) / static_cast<double>(b.size());
  w.se = std::sqrt(qa + qb);
  if (w.se == 0) {
    w.p = w.diff == 0 ? 1 : kNaN;
    w.lo = w.hi = w.diff;
    return w;
  }
  w.df = (qa + qb) * (qa + qb) /
         (qa * qa / static_cast<double>(a.size() - 1) + qb * qb / static_cast<double>(b.size() - 1));
  w.t = w.diff / w.se;
  w.p = 2 * (1 - StudentTCdf(std::fabs(w.t), w.df));
  const double q = StudentTQuantile((1 + level) / 2, w.df);
  w.lo = w.diff - q * w.se;
  w.hi = w.diff + q * w.se;
  return w;
}

Interval HierarchicalBootstrap(const std::vector<std::vector<double>>& groups,
                               const std::vector<std::vector<double>>* minus, int replicates,
                               uint64_t seed, double level) {
  std::mt19937_64 rng(seed);
  auto draw = [&rng](const std::vector<std::vector<double>>& g) {
    std::uniform_int_distribution<size_t> pick_group(0, g.size() - 1);
    double sum = 0;
    for (size_t k = 0; k < g.size(); ++k) {
      const std::vector<double>& v = g[pick_group(rng)];
      std::uniform_int_distribution<size_t> pick(0, v.size() - 1);
      double s = 0;
      for (size_t i = 0; i < v.size(); ++i) s += v[pick(rng)];
      sum += s / static_cast<double>(v.size());
    }
    return sum / static_cast<double>(g.size());
  };
  std::vector<double> stats(static_cast<size_t>(replicates));
  for (double& s : stats) s = draw(groups) - (minus != nullptr ? draw(*minus) : 0.0);
  std::sort(stats.begin(), stats.end());
  auto quantile = [&](double q) {
    const double pos = q * static_cast<double>(stats.size() - 1);
    const size_t i = static_cast<size_t>(std::floor(pos));
    const double f = pos - static_cast<double>(i);
    return i + 1 < stats.size() ? stats[i] * (1 - f) + stats[i + 1] * f : stats[i];
  };
  return Interval{quantile((1 - level) / 2), quantile((1 + level) / 2)};
}

std::vector<double> SeedMeans(const StudyModel& model, Metric m, double cap) {
  std::vector<double> means;
  for (const std::vector<double>& v : EpisodeValues(model, m, cap)) means.push_back(Mean(v));
  return means;
}

SeedStat ComputeSeedStat(const StudyModel& model, Metric m, const StudyOptions& o) {
  SeedStat s;
  s.metric = m;
  const std::vector<double> means = SeedMeans(model, m, o.ttc_cap_s);
  s.seeds = static_cast<int>(means.size());
  const MeanCi t = MeanConfidenceInterval(means);
  s.mean = t.mean;
  s.sd = t.sd;
  if (BoundedMetric(m)) {
    const Interval b = HierarchicalBootstrap(EpisodeValues(model, m, o.ttc_cap_s), nullptr,
                                             o.bootstrap_replicates, o.bootstrap_seed);
    s.lo = b.lo;
    s.hi = b.hi;
    s.method = "hierarchical_bootstrap";
  } else {
    s.lo = t.lo;
    s.hi = t.hi;
    s.method = "t";
  }
  return s;
}

SeedDifference ComputeSeedDifference(const StudyModel& reference, const StudyModel& model, Metric m,
                                     const StudyOptions& o) {
  SeedDifference d;
  d.metric = m;
  d.welch = WelchTest(SeedMeans(reference, m, o.ttc_cap_s), SeedMeans(model, m, o.ttc_cap_s));
  if (BoundedMetric(m)) {
    const std::vector<std::vector<double>> ref = EpisodeValues(reference, m, o.ttc_cap_s);
    const Interval b = HierarchicalBootstrap(EpisodeValues(model, m, o.ttc_cap_s), &ref,
                                             o.bootstrap_replicates, o.bootstrap_seed);
    d.lo = b.lo;
    d.hi = b.hi;
    d.method = "welch_p_bootstrap_interval";
  } else {
    d.lo = d.welch.lo;
    d.hi = d.welch.hi;
    d.method = "welch";
  }
  return d;
}

absl::StatusOr<double> MeanTrainingReturn(const std::string& run_dir) {
  const std::string path = (std::filesystem::path(run_dir) / "metrics.csv").string();
  absl::StatusOr<CsvTable> t = ReadNumericCsv(path, true);
  if (!t.ok()) return t.status();
  const int version = t->Column("policy_version"), phase = t->Column("phase"),
            ret = t->Column("ep_return_mean100");
  if (version < 0 || phase < 0 || ret < 0) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' lacks policy_version, phase or ep_return_mean100"));
  }
  std::map<int64_t, double> by_version;  // PPO rows only
  for (const std::vector<double>& row : t->rows) {
    if (row[phase] != 2) continue;
    by_version[static_cast<int64_t>(row[version])] = row[ret];
  }
  double sum = 0;
  int n = 0;
  for (const auto& [v, r] : by_version) {
    if (std::isnan(r)) continue;
    sum += r;
    ++n;
  }
  if (n == 0) return absl::InvalidArgumentError(absl::StrCat("'", path, "' has no PPO row with episodes"));
  return sum / n;
}

namespace {

std::string Fig6SeedsScript(const std::vector<std::string>& labels, const std::string& episodes_csv,
                            const std::string& means_csv, double cap, int seeds) {
  std::string xtics = "set xtics (";
  for (size_t i = 0; i < labels.size(); ++i) {
    absl::StrAppend(&xtics, i ? ", " : "", GnuplotQuote(labels[i]), " ", i);
  }
  xtics += ")\n";
  const int M = static_cast<int>(labels.size());
  std::string gp = absl::StrCat(
      "reset\nset datafile separator ','\nset datafile columnheaders\n",
      "set style fill solid 0.35 border -1\nset style boxplot outliers pointtype 7\n",
      "set pointsize 0.4\nset boxwidth 0.5\nset grid ytics lc rgb '#dddddd'\nunset key\n", xtics,
      absl::StrFormat("set xrange [-0.6:%f]\n", M - 0.4), "set multiplot layout 2,2 title ",
      GnuplotQuote(absl::StrFormat("Driving metrics: episodes pooled over %d seeds a model (boxes), "
                                   "seed means (black diamonds)",
                                   seeds)),
      "\n");
  const Metric fig[4] = {Metric::kTtcBelow1s, Metric::kMinTtc, Metric::kMeanSpeed, Metric::kDistance};
  for (int p = 0; p < 4; ++p) {
    std::string title = MetricTitle(fig[p]);
    if (fig[p] == Metric::kMinTtc) title = absl::StrFormat("minimum TTC (s), capped at %g s", cap);
    absl::StrAppend(&gp, "set title ", GnuplotQuote(title), "\nset ylabel ", GnuplotQuote(title),
                    "\nplot for [i=0:", M - 1, "] ", GnuplotQuote(episodes_csv),
                    " using (i):(column(1)==i ? column(", 3 + p, ") : NaN) with boxplot lc i+1, ",
                    GnuplotQuote(means_csv), " using 1:", 3 + p,
                    " with points pointtype 13 pointsize 1.1 lc rgb 'black'\n");
  }
  gp += "unset multiplot\n";
  return gp;
}

}  // namespace

absl::Status WriteStudy(const std::vector<StudyModel>& models, const std::optional<RunResult>& idm,
                        const std::string& out_dir, const StudyOptions& o, FigureRenderer* renderer,
                        std::string* table) {
  if (models.empty()) return absl::InvalidArgumentError("study needs at least one model");
  // Every run must have faced the same episodes.
  std::set<uint64_t> reference_seeds;
  for (const EpisodeMetrics& e : models[0].runs[0].episodes) reference_seeds.insert(e.seed);
  auto same_episodes = [&](const RunResult& r) {
    std::set<uint64_t> s;
    for (const EpisodeMetrics& e : r.episodes) s.insert(e.seed);
    return s == reference_seeds;
  };
  for (const StudyModel& m : models) {
    if (m.runs.size() < 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("model '", m.name, "' has ", m.runs.size(), " seed(s); a study needs at least 2"));
    }
    for (const RunResult& r : m.runs) {
      if (r.episodes.empty() || !same_episodes(r)) {
        return absl::InvalidArgumentError(absl::StrCat("run '", r.label, "' (", r.dir,
                                                       ") was not evaluated on the same episodes as '",
                                                       models[0].runs[0].label, "'"));
      }
    }
  }
  if (idm.has_value() && !same_episodes(*idm)) {
    return absl::InvalidArgumentError(absl::StrCat("the IDM run (", idm->dir, ") was not evaluated on the same episodes"));
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", out_dir, "': ", ec.message()));
  auto write = [&](const std::string& name, const std::string& text) {
    return WriteFileAtomic((std::filesystem::path(out_dir) / name).string(), text);
  };
  const double cap = o.ttc_cap_s;

  // seed_means.csv: a row per model and seed (and the IDM ego), plain means over the episodes.
  std::string means_csv = "model,seed";
  for (Metric m : kStudyMetrics) absl::StrAppend(&means_csv, ",", MetricName(m));
  means_csv += "\n";
  auto means_row = [&](const std::string& name, const std::string& seed, const RunResult& r) {
    std::string row = absl::StrCat(name, ",", seed);
    for (Metric m : kStudyMetrics) {
      double s = 0;
      for (const EpisodeMetrics& e : r.episodes) s += MetricValue(e, m, cap);
      absl::StrAppend(&row, ",", FormatDouble17(s / static_cast<double>(r.episodes.size())));
    }
    return row + "\n";
  };
  for (const StudyModel& m : models) {
    for (size_t k = 0; k < m.runs.size(); ++k) means_csv += means_row(m.name, absl::StrCat(m.seeds[k]), m.runs[k]);
  }
  if (idm.has_value()) means_csv += means_row("idm", "", *idm);
  if (absl::Status s = write("seed_means.csv", means_csv); !s.ok()) return s;

  // seed_stats.csv and seed_differences.csv.
  std::string stats_csv = "model,metric,seeds,mean,sd,ci_low,ci_high,interval\n";
  std::string diff_csv = "model,reference,metric,difference,ci_low,ci_high,interval,welch_t,welch_df,p\n";
  std::vector<std::vector<SeedStat>> stats(models.size());
  std::vector<std::vector<SeedDifference>> diffs(models.size());
  for (size_t i = 0; i < models.size(); ++i) {
    for (Metric m : kStudyMetrics) {
      const SeedStat s = ComputeSeedStat(models[i], m, o);
      stats[i].push_back(s);
      absl::StrAppend(&stats_csv, models[i].name, ",", MetricName(m), ",", s.seeds, ",", FormatDouble17(s.mean),
                      ",", FormatDouble17(s.sd), ",", FormatDouble17(s.lo), ",", FormatDouble17(s.hi), ",",
                      s.method, "\n");
      if (i == 0) continue;
      const SeedDifference d = ComputeSeedDifference(models[0], models[i], m, o);
      diffs[i].push_back(d);
      absl::StrAppend(&diff_csv, models[i].name, ",", models[0].name, ",", MetricName(m), ",",
                      FormatDouble17(d.welch.diff), ",", FormatDouble17(d.lo), ",", FormatDouble17(d.hi), ",",
                      d.method, ",", FormatDouble17(d.welch.t), ",", FormatDouble17(d.welch.df), ",",
                      FormatDouble17(d.welch.p), "\n");
    }
  }
  if (absl::Status s = write("seed_stats.csv", stats_csv); !s.ok()) return s;
  if (absl::Status s = write("seed_differences.csv", diff_csv); !s.ok()) return s;

  // The training return (Figure 5's claims), when the training run folders are given.
  std::string training_md;
  HtmlTable training_table, training_diff_table;
  if (!o.runs_root.empty()) {
    std::vector<std::vector<double>> returns(models.size());
    std::string csv = "model,seed,mean_training_return\n";
    for (size_t i = 0; i < models.size(); ++i) {
      for (int seed : models[i].seeds) {
        const std::string dir =
            (std::filesystem::path(o.runs_root) / absl::StrCat(models[i].name, "-s", seed)).string();
        absl::StatusOr<double> r = MeanTrainingReturn(dir);
        if (!r.ok()) return r.status();
        returns[i].push_back(*r);
        absl::StrAppend(&csv, models[i].name, ",", seed, ",", FormatDouble17(*r), "\n");
      }
    }
    if (absl::Status s = write("training_return.csv", csv); !s.ok()) return s;
    std::string dcsv = "model,other,difference,ci_low,ci_high,welch_t,welch_df,p\n";
    training_md = "\nTraining return: the mean of the last-100-episode return over each run's PPO updates "
                  "(metrics.csv), mean over seeds [95% t interval]\n\n| model | seeds | training return |\n|---|---|---|\n";
    training_table.caption = "Training return: the mean of the last-100-episode return over each run's PPO "
                             "updates (metrics.csv), mean over seeds [95% t interval]";
    training_table.header = {"model", "seeds", "training return"};
    for (size_t i = 0; i < models.size(); ++i) {
      const MeanCi c = MeanConfidenceInterval(returns[i]);
      const std::string cell = absl::StrCat(Num(c.mean), " [", Num(c.lo), ", ", Num(c.hi), "]");
      absl::StrAppend(&training_md, "| ", models[i].name, " | ", returns[i].size(), " | ", cell, " |\n");
      training_table.rows.push_back({models[i].name, absl::StrCat(returns[i].size()), cell});
    }
    training_diff_table.caption = "Training return, every pair (row minus column model; Welch over seeds)";
    training_diff_table.header = {"model", "other", "difference", "95% interval", "p"};
    training_md += "\nTraining return, every pair (row minus column model; Welch over seeds)\n\n"
                   "| model | other | difference | interval | p |\n|---|---|---|---|---|\n";
    for (size_t i = 0; i < models.size(); ++i) {
      for (size_t j = 0; j < models.size(); ++j) {
        if (i == j) continue;
        const WelchResult w = WelchTest(returns[j], returns[i]);
        absl::StrAppend(&dcsv, models[i].name, ",", models[j].name, ",", FormatDouble17(w.diff), ",",
                        FormatDouble17(w.lo), ",", FormatDouble17(w.hi), ",", FormatDouble17(w.t), ",",
                        FormatDouble17(w.df), ",", FormatDouble17(w.p), "\n");
        if (i < j) continue;  // each pair once in the table
        const std::string interval = absl::StrCat("[", Num(w.lo), ", ", Num(w.hi), "]");
        absl::StrAppend(&training_md, "| ", models[i].name, " | ", models[j].name, " | ", Num(w.diff), " | ",
                        interval, " | ", Num(w.p, 3), " |\n");
        training_diff_table.rows.push_back(
            {models[i].name, models[j].name, Num(w.diff), interval, Num(w.p, 3)});
      }
    }
    if (absl::Status s = write("training_differences.csv", dcsv); !s.ok()) return s;
  }

  // Figure 6 over seeds: episodes pooled per model (boxes), seed means (points), the IDM ego.
  std::vector<std::string> labels;
  std::string ep_csv = "model_index,seed,ttc_below_1s_ratio,min_ttc_s,mean_speed_mps,distance_m\n";
  std::string pt_csv = "model_index,seed,ttc_below_1s_ratio,min_ttc_s,mean_speed_mps,distance_m\n";
  const Metric fig[4] = {Metric::kTtcBelow1s, Metric::kMinTtc, Metric::kMeanSpeed, Metric::kDistance};
  for (size_t i = 0; i < models.size(); ++i) {
    labels.push_back(models[i].name);
    for (size_t k = 0; k < models[i].runs.size(); ++k) {
      std::string pt = absl::StrCat(i, ",", models[i].seeds[k]);
      for (Metric m : fig) {
        double s = 0;
        for (const EpisodeMetrics& e : models[i].runs[k].episodes) {
          s += MetricValue(e, m, cap);
        }
        absl::StrAppend(&pt, ",", FormatDouble17(s / static_cast<double>(models[i].runs[k].episodes.size())));
      }
      pt_csv += pt + "\n";
      for (const EpisodeMetrics& e : models[i].runs[k].episodes) {
        absl::StrAppend(&ep_csv, i, ",", models[i].seeds[k]);
        for (Metric m : fig) absl::StrAppend(&ep_csv, ",", FormatDouble17(MetricValue(e, m, cap)));
        ep_csv += "\n";
      }
    }
  }
  if (idm.has_value()) {
    labels.push_back("IDM");
    for (const EpisodeMetrics& e : idm->episodes) {
      absl::StrAppend(&ep_csv, models.size(), ",-1");
      for (Metric m : fig) absl::StrAppend(&ep_csv, ",", FormatDouble17(MetricValue(e, m, cap)));
      ep_csv += "\n";
    }
  }
  if (absl::Status s = write("fig6_seeds_episodes.csv", ep_csv); !s.ok()) return s;
  if (absl::Status s = write("fig6_seeds_means.csv", pt_csv); !s.ok()) return s;
  Figure figure;
  figure.name = "fig6_seeds";
  figure.title = "Figure 6 over seeds";
  figure.caption = "Box plots over the episodes of each model pooled over its seeds (boxes: quartiles, whiskers: "
                   "1.5 IQR, dots: outliers); black diamonds: the seed means; the IDM ego on the same episodes.";
  figure.data_files = {"fig6_seeds_episodes.csv", "fig6_seeds_means.csv"};
  (void)renderer->Render(out_dir,
                         Fig6SeedsScript(labels, "fig6_seeds_episodes.csv", "fig6_seeds_means.csv", cap,
                                         static_cast<int>(models[0].runs.size())),
                         FigureSize{1100, 860}, &figure);

  // Tables: markdown (printed) and HTML.
  std::string md = absl::StrCat("| model | seeds |");
  for (Metric m : kStudyMetrics) absl::StrAppend(&md, " ", MetricTitle(m), " |");
  md += "\n|---|---|";
  for (size_t k = 0; k < std::size(kStudyMetrics); ++k) md += "---|";
  md += "\n";
  HtmlTable means_table;
  means_table.caption = "Mean over seeds of the seed means [95% interval over seeds: t for means, hierarchical "
                        "bootstrap for rates and ratios]";
  means_table.header = {"model", "seeds"};
  for (Metric m : kStudyMetrics) means_table.header.push_back(MetricTitle(m));
  for (size_t i = 0; i < models.size(); ++i) {
    std::vector<std::string> row = {models[i].name, absl::StrCat(models[i].runs.size())};
    absl::StrAppend(&md, "| ", models[i].name, " | ", models[i].runs.size(), " |");
    for (const SeedStat& s : stats[i]) {
      const std::string cell = absl::StrCat(Num(s.mean), " [", Num(s.lo), ", ", Num(s.hi), "]");
      row.push_back(cell);
      absl::StrAppend(&md, " ", cell, " |");
    }
    md += "\n";
    means_table.rows.push_back(std::move(row));
  }
  if (idm.has_value()) {
    std::vector<std::string> row = {"IDM ego", "-"};
    absl::StrAppend(&md, "| IDM ego | - |");
    for (Metric m : kStudyMetrics) {
      double s = 0;
      for (const EpisodeMetrics& e : idm->episodes) s += MetricValue(e, m, cap);
      const std::string cell = Num(s / static_cast<double>(idm->episodes.size()));
      row.push_back(cell);
      absl::StrAppend(&md, " ", cell, " |");
    }
    md += "\n";
    means_table.rows.push_back(std::move(row));
  }
  md += absl::StrCat("\nDifferences to ", models[0].name,
                     " (mean over seeds; 95% interval: Welch over seed means, hierarchical bootstrap for "
                     "rates and ratios; p: Welch's two-sided)\n\n| model | metric | difference | interval | p |\n"
                     "|---|---|---|---|---|\n");
  HtmlTable diff_table;
  diff_table.caption = absl::StrCat("Differences to ", models[0].name,
                                    " over seeds (Welch's t over the seed means; the interval of rates and "
                                    "ratios from the hierarchical bootstrap)");
  diff_table.header = {"model", "metric", "difference", "95% interval", "Welch t", "df", "p"};
  for (size_t i = 1; i < models.size(); ++i) {
    for (const SeedDifference& d : diffs[i]) {
      const std::string interval = absl::StrCat("[", Num(d.lo), ", ", Num(d.hi), "]");
      diff_table.rows.push_back({models[i].name, MetricTitle(d.metric), Num(d.welch.diff), interval,
                                 Num(d.welch.t, 3), Num(d.welch.df, 3), Num(d.welch.p, 3)});
      absl::StrAppend(&md, "| ", models[i].name, " | ", MetricTitle(d.metric), " | ", Num(d.welch.diff), " | ",
                      interval, " | ", Num(d.welch.p, 3), " |\n");
    }
  }
  HtmlReport report("avdrl evaluation: study over seeds");
  report.Section("Models and seeds");
  report.Table(means_table);
  report.Section("Differences to the reference");
  report.Table(diff_table);
  report.Section("Figure 6 over seeds");
  report.AddFigure(figure);
  std::vector<std::pair<std::string, std::string>> links = {
      {"seed_means.csv", "seed_means.csv"},
      {"seed_stats.csv", "seed_stats.csv"},
      {"seed_differences.csv", "seed_differences.csv"}};
  if (!o.runs_root.empty()) {
    report.Section("Training return over seeds");
    report.Table(training_table);
    report.Table(training_diff_table);
    links.push_back({"training_return.csv", "training_return.csv"});
    links.push_back({"training_differences.csv", "training_differences.csv"});
  }
  report.Links(links);
  if (absl::Status s = write("index.html", report.Render()); !s.ok()) return s;
  if (table != nullptr) *table = md + training_md;
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
