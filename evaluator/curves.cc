#include "evaluator/curves.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"
#include "proto/run.pb.h"

namespace avdrl::evaluator {

namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Run {
  std::string name, dir;
  CsvTable metrics;
  uint64_t seed = 0;
  std::vector<double> x;  // policy steps: imitation_env_steps + env_steps
};

std::string Num(double v) { return FormatDouble17(v); }

// What a column is, for axis labels and titles.
std::string Describe(const std::string& column) {
  static const std::map<std::string, std::string> names = {
      {"ep_return_mean100", "training return (last 100 episodes)"},
      {"crash_rate100", "crash rate (last 100 episodes)"},
      {"offroad_rate100", "off-road rate (last 100 episodes)"},
      {"distance_mean100_m", "distance per episode, m (last 100)"},
      {"speed_mean100_mps", "mean speed, m/s (last 100 episodes)"},
      {"policy_loss", "PPO policy loss"},
      {"value_loss", "PPO value loss"},
      {"approx_kl", "approximate KL of the update"},
      {"entropy", "policy entropy"},
      {"explained_variance", "explained variance of the value"},
      {"imitation_loss", "imitation loss"},
      {"steps_per_s", "env steps per second"},
      {"lag_mean", "policy lag of the batch (service)"},
      {"log_std_mean", "mean log standard deviation"},
  };
  auto it = names.find(column);
  return it == names.end() ? column : it->second;
}

absl::Status LoadRun(const std::string& dir, Run* run, std::string* config_key) {
  run->dir = dir;
  const std::string metrics = (fs::path(dir) / "metrics.csv").string();
  absl::StatusOr<CsvTable> t = ReadNumericCsv(metrics, /*has_header=*/true);
  if (!t.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("run '", dir, "': ", t.status().message()));
  }
  run->metrics = std::move(*t);
  const int steps = run->metrics.Column("env_steps"), imitation = run->metrics.Column("imitation_env_steps");
  if (steps < 0) {
    return absl::InvalidArgumentError(absl::StrCat("run '", dir, "': ", metrics, " has no env_steps column"));
  }
  for (const std::vector<double>& row : run->metrics.rows) {
    run->x.push_back(row[steps] + (imitation >= 0 ? row[imitation] : 0.0));
  }
  proto::RunConfig config;
  const std::string config_path = (fs::path(dir) / "config.pbtxt").string();
  if (absl::Status s = ReadTextProtoFile(config_path, &config); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("run '", dir, "': ", s.message()));
  }
  run->seed = config.train().seed();
  // Seeds of one config: the same config once the seed, the expert (each seed of an attention
  // model imitates the baseline of its own seed), the run's length and checkpointing, and the
  // service sections (which do not change what is trained) are left out.
  config.mutable_train()->clear_seed();
  config.mutable_train()->clear_expert_checkpoint();
  config.mutable_train()->clear_total_env_steps();
  config.mutable_train()->clear_checkpoint_every_updates();
  config.mutable_train()->clear_keep_checkpoints();
  config.clear_learner();
  config.clear_actor();
  *config_key = config.SerializeAsString();
  return absl::OkStatus();
}

}  // namespace

std::vector<std::string> DistinctRunNames(const std::vector<std::string>& run_dirs) {
  // Each folder's path components, without a trailing "run" (a sweep trial's TRIAL/run).
  std::vector<std::vector<std::string>> parts;
  for (const std::string& d : run_dirs) {
    std::vector<std::string> c;
    for (const fs::path& part : fs::path(d).lexically_normal()) {
      if (!part.empty() && part != "/" && part != ".") c.push_back(part.string());
    }
    if (c.size() > 1 && c.back() == "run") c.pop_back();
    parts.push_back(std::move(c));
  }
  auto suffix = [&](size_t i, size_t k) {
    const std::vector<std::string>& c = parts[i];
    k = std::min(k, c.size());
    return absl::StrJoin(c.end() - static_cast<std::ptrdiff_t>(k), c.end(), "/");
  };
  std::vector<std::string> names(run_dirs.size());
  for (size_t i = 0; i < run_dirs.size(); ++i) {
    for (size_t k = 1;; ++k) {
      names[i] = suffix(i, k);
      bool unique = true;
      for (size_t j = 0; j < run_dirs.size() && unique; ++j) unique = j == i || suffix(j, k) != names[i];
      if (unique || k >= parts[i].size()) break;
    }
  }
  std::map<std::string, int> seen;  // the same folder given twice
  for (std::string& n : names) {
    if (const int k = seen[n]++; k > 0) n = absl::StrCat(n, "#", k + 1);
  }
  return names;
}

const std::vector<std::string>& DefaultCurveColumns() {
  static const std::vector<std::string> cols = {
      "ep_return_mean100", "crash_rate100", "offroad_rate100", "distance_mean100_m", "policy_loss",
      "value_loss",        "approx_kl",     "entropy",         "explained_variance", "imitation_loss",
      "steps_per_s",       "lag_mean"};
  return cols;
}

std::vector<CurveGroup> GroupRunsBySeed(const std::vector<std::string>& run_names,
                                        const std::vector<std::string>& config_keys) {
  std::vector<CurveGroup> groups;
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < config_keys.size(); ++i) {
    auto [it, fresh] = index.emplace(config_keys[i], groups.size());
    if (fresh) groups.push_back(CurveGroup{run_names[i], {}});
    groups[it->second].runs.push_back(static_cast<int>(i));
  }
  for (CurveGroup& g : groups) {
    if (g.runs.size() > 1) g.label = absl::StrCat(g.label, " + ", g.runs.size() - 1, " more seed(s)");
  }
  return groups;
}

MeanBand MeanWithBand(const std::vector<std::vector<double>>& xs, const std::vector<std::vector<double>>& ys) {
  MeanBand band;
  if (xs.empty()) return band;
  // The x values every run has (runs of one config log the same steps, up to the shortest run).
  std::vector<double> common = xs[0];
  for (size_t r = 1; r < xs.size(); ++r) {
    std::vector<double> sorted = xs[r], out;
    std::sort(sorted.begin(), sorted.end());
    std::set_intersection(common.begin(), common.end(), sorted.begin(), sorted.end(), std::back_inserter(out));
    common = std::move(out);
  }
  for (double x : common) {
    double sum = 0, sum2 = 0;
    int n = 0;
    for (size_t r = 0; r < xs.size(); ++r) {
      const auto it = std::lower_bound(xs[r].begin(), xs[r].end(), x);
      const double y = ys[r][static_cast<size_t>(it - xs[r].begin())];
      if (!std::isfinite(y)) continue;
      sum += y;
      ++n;
    }
    if (n == 0) continue;
    const double mean = sum / n;
    for (size_t r = 0; r < xs.size(); ++r) {
      const auto it = std::lower_bound(xs[r].begin(), xs[r].end(), x);
      const double y = ys[r][static_cast<size_t>(it - xs[r].begin())];
      if (std::isfinite(y)) sum2 += (y - mean) * (y - mean);
    }
    band.x.push_back(x);
    band.mean.push_back(mean);
    band.stddev.push_back(std::sqrt(sum2 / n));
    band.n.push_back(n);
  }
  return band;
}

namespace {

absl::Status DrawOnce(const CurvesOptions& o, std::ostream* out) {
  if (o.run_dirs.empty()) return absl::InvalidArgumentError("curves: give at least one run dir");
  std::vector<Run> runs(o.run_dirs.size());
  std::vector<std::string> keys(o.run_dirs.size());
  for (size_t i = 0; i < o.run_dirs.size(); ++i) {
    if (absl::Status s = LoadRun(o.run_dirs[i], &runs[i], &keys[i]); !s.ok()) return s;
  }
  const std::vector<std::string> names = DistinctRunNames(o.run_dirs);
  for (size_t i = 0; i < runs.size(); ++i) runs[i].name = names[i];
  const std::vector<CurveGroup> groups = GroupRunsBySeed(names, keys);
  std::vector<std::string> columns = o.columns.empty() ? DefaultCurveColumns() : o.columns;
  std::vector<std::string> drawn;
  for (const std::string& c : columns) {
    bool any = false;
    for (const Run& r : runs) any = any || r.metrics.Column(c) >= 0;
    if (any) {
      drawn.push_back(c);
    } else if (!o.columns.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("curves: no run's metrics.csv has a column '", c, "'"));
    }
  }

  const std::string fig_dir = (fs::path(o.out_dir) / "figures").string();
  std::error_code ec;
  fs::create_directories(fig_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", fig_dir, "': ", ec.message()));
  FigureRenderer renderer(o.gnuplot);
  HtmlReport report("Learning curves");
  report.Paragraph(absl::StrCat(runs.size(), " run(s) in ", groups.size(),
                                " config(s); runs of one config (seeds) are drawn as their mean with a band of +- one "
                                "standard deviation across seeds, the others as lines. x: policy steps (imitation + PPO)."));
  HtmlTable table;
  table.caption = "Runs";
  table.header = {"run", "folder", "config group", "seed", "rows", "policy steps", "training return (last)"};
  std::string runs_csv = "run,dir,group,seed,rows,policy_steps,ep_return_mean100\n";
  for (size_t g = 0; g < groups.size(); ++g) {
    for (int i : groups[g].runs) {
      const Run& r = runs[i];
      const int ret = r.metrics.Column("ep_return_mean100");
      const double last_x = r.x.empty() ? kNaN : r.x.back();
      const double last_ret = r.metrics.rows.empty() || ret < 0 ? kNaN : r.metrics.rows.back()[ret];
      // The page shows the figures to read; runs.csv keeps them exact.
      table.rows.push_back({r.name, r.dir, groups[g].label, std::to_string(r.seed), std::to_string(r.metrics.rows.size()),
                            absl::StrFormat("%.0f", last_x),
                            std::isfinite(last_ret) ? absl::StrFormat("%.2f", last_ret) : std::string("n/a")});
      absl::StrAppend(&runs_csv, r.name, ",", r.dir, ",", g, ",", r.seed, ",", r.metrics.rows.size(), ",", Num(last_x),
                      ",", Num(last_ret), "\n");
    }
  }
  report.Table(table);
  if (absl::Status s = WriteFileAtomic((fs::path(o.out_dir) / "runs.csv").string(), runs_csv); !s.ok()) return s;

  for (const std::string& c : drawn) {
    std::vector<std::string> plots, files;
    for (size_t g = 0; g < groups.size(); ++g) {
      const CurveGroup& group = groups[g];
      const int colour = static_cast<int>(g) + 1;
      if (group.runs.size() == 1) {
        const Run& r = runs[group.runs[0]];
        const int col = r.metrics.Column(c);
        if (col < 0) continue;
        std::string csv = absl::StrCat("x,", c, "\n");
        for (size_t k = 0; k < r.x.size(); ++k) absl::StrAppend(&csv, Num(r.x[k]), ",", Num(r.metrics.rows[k][col]), "\n");
        const std::string file = absl::StrCat(c, "-", g, ".csv");
        if (absl::Status s = WriteFileAtomic((fs::path(fig_dir) / file).string(), csv); !s.ok()) return s;
        files.push_back(file);
        plots.push_back(absl::StrCat("'", file, "' using 1:2 with lines lw 1.5 lc ", colour, " title ",
                                     GnuplotQuote(group.label)));
        continue;
      }
      std::vector<std::vector<double>> xs, ys;
      for (int i : group.runs) {
        const Run& r = runs[i];
        const int col = r.metrics.Column(c);
        if (col < 0) continue;
        // x ascending with its y (rows are in version order; a resumed run's are already cut back).
        std::vector<std::pair<double, double>> xy;
        for (size_t k = 0; k < r.x.size(); ++k) xy.emplace_back(r.x[k], r.metrics.rows[k][col]);
        std::sort(xy.begin(), xy.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        xy.erase(std::unique(xy.begin(), xy.end(), [](const auto& a, const auto& b) { return a.first == b.first; }), xy.end());
        xs.emplace_back();
        ys.emplace_back();
        for (const auto& [x, y] : xy) {
          xs.back().push_back(x);
          ys.back().push_back(y);
        }
      }
      const MeanBand band = MeanWithBand(xs, ys);
      if (band.x.empty()) continue;
      std::string csv = absl::StrCat("x,mean,low,high,runs\n");
      for (size_t k = 0; k < band.x.size(); ++k) {
        absl::StrAppend(&csv, Num(band.x[k]), ",", Num(band.mean[k]), ",", Num(band.mean[k] - band.stddev[k]), ",",
                        Num(band.mean[k] + band.stddev[k]), ",", band.n[k], "\n");
      }
      const std::string file = absl::StrCat(c, "-", g, ".csv");
      if (absl::Status s = WriteFileAtomic((fs::path(fig_dir) / file).string(), csv); !s.ok()) return s;
      files.push_back(file);
      plots.push_back(absl::StrCat("'", file, "' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc ",
                                   colour, " notitle"));
      plots.push_back(absl::StrCat("'", file, "' using 1:2 with lines lw 2 lc ", colour, " title ",
                                   GnuplotQuote(absl::StrCat(group.label, " (mean)"))));
    }
    Figure fig;
    fig.name = c;
    fig.title = Describe(c);
    fig.caption = absl::StrCat(c, " (metrics.csv) against policy steps.");
    fig.data_files = files;
    const std::string script = absl::StrCat(
        "reset\nset datafile separator ','\nset key outside bottom center horizontal\nset grid\n"
        "set xlabel 'policy steps (imitation + PPO)'\nset ylabel ", GnuplotQuote(Describe(c)), "\n",
        plots.empty() ? "set label 1 'no data' at graph 0.45, graph 0.5\nplot [0:1] [0:1] NaN notitle\n"
                      : absl::StrCat("plot ", absl::StrJoin(plots, ", \\\n     "), "\n"));
    (void)renderer.Render(fig_dir, script, FigureSize{900, 520}, &fig);
    report.AddFigure(fig, "figures/");
  }
  report.Links({{"runs.csv: the runs and their groups", "runs.csv"}});
  const std::string index = (fs::path(o.out_dir) / "index.html").string();
  if (absl::Status s = WriteFileAtomic(index, report.Render()); !s.ok()) return s;
  if (out != nullptr) {
    *out << "curves: " << runs.size() << " run(s), " << groups.size() << " config group(s), " << drawn.size()
         << " figure(s)" << (renderer.available() ? "" : " (gnuplot not found: scripts and data only)") << "; report "
         << index << "\n";
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CurvesCommand(const CurvesOptions& options, std::ostream* out) {
  for (int refresh = 1;; ++refresh) {
    if (absl::Status s = DrawOnce(options, out); !s.ok()) return s;
    if (options.watch.count() <= 0) return absl::OkStatus();
    if (options.max_refreshes > 0 && refresh >= options.max_refreshes) return absl::OkStatus();
    const auto until = std::chrono::steady_clock::now() + options.watch;
    while (std::chrono::steady_clock::now() < until) {
      if (options.stop != nullptr && options.stop->load()) return absl::OkStatus();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
}

}  // namespace avdrl::evaluator
