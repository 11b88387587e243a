#include "evaluator/commands.h"

#include <algorithm>
#include <filesystem>
#include <optional>
#include <map>
#include <set>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/rl/checkpoint.h"
#include "common/rl/presets.h"
#include "common/service/control_client.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/episode_runner.h"
#include "evaluator/html_report.h"
#include "evaluator/progress.h"
#include "evaluator/replay.h"
#include "evaluator/trace_io.h"
#include "google/protobuf/text_format.h"
#include "spdlog/spdlog.h"

namespace avdrl::evaluator {
namespace {

constexpr char kTraceCsvFileName[] = "trace.csv";
constexpr FigureSize kCurveSize{1100, 760};
// How finely the follower's waits are sliced to notice a stop request (ms).
constexpr std::chrono::milliseconds kStopPoll{100};

std::string Path(const std::string& dir, const std::string& name) {
  return (std::filesystem::path(dir) / name).string();
}

absl::Status MakeDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create folder '", dir, "': ", ec.message()));
  return absl::OkStatus();
}

std::string DefaultLabel(const proto::CheckpointInfo& c) {
  if (!c.scripted_policy().empty()) return c.scripted_policy();
  const std::string arch =
      c.attention_heads() > 0 ? absl::StrCat("attention-", c.attention_heads(), "h") : "baseline";
  return absl::StrCat(arch, "@v", c.policy_version());
}

std::string Cell(double v) { return std::isfinite(v) ? absl::StrFormat("%.4g", v) : std::string("n/a"); }

int DefaultThreads(int requested) {
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

// What both `run` and `explain` leave in a folder: metrics, summary, run info, report.
struct RunOutputs {
  proto::RunInfo info;
  std::vector<EpisodeMetrics> metrics;
  const Explainer* explainer = nullptr;  // null: no explainability section
  bool has_trace = false;
  bool has_trace_csv = false;
  double ttc_cap_s = kDefaultTtcCapS;
  std::string gnuplot;
  // Replays written into replays/: (what the episode shows, episode number, has an MP4).
  struct ReplayLink {
    std::string reason;
    int episode;
    bool mp4;
  };
  std::vector<ReplayLink> replays;
};

absl::StatusOr<Summary> WriteRunOutputs(const RunOutputs& r, const std::string& dir, std::ostream* out) {
  const Summary summary = Summarise(r.metrics, r.ttc_cap_s);
  if (absl::Status st = WriteFileAtomic(Path(dir, kEpisodesFileName), EpisodesCsv(r.metrics)); !st.ok()) return st;
  if (absl::Status st = WriteFileAtomic(Path(dir, kSummaryFileName), SummaryJson(summary, r.info)); !st.ok()) return st;
  std::string info_text;
  google::protobuf::TextFormat::PrintToString(r.info, &info_text);
  if (absl::Status st = WriteFileAtomic(Path(dir, kRunInfoFileName), info_text); !st.ok()) return st;

  FigureRenderer renderer(r.gnuplot);
  if (!renderer.available()) {
    spdlog::warn("gnuplot ('{}') not found: figures are left as .gp scripts beside their CSV files",
                 renderer.binary());
  }
  HtmlReport report(absl::StrCat("avdrl evaluation: ", r.info.label()));
  const proto::CheckpointInfo& c = r.info.checkpoint();
  report.Section("Run");
  HtmlTable run;  // no header row: a two-column key/value table
  const proto::SimConfig& sim = r.info.sim();
  run.rows = {{"model", r.info.label()},
              {"architecture", c.architecture()},
              {"parameters", absl::StrCat(c.parameter_count())},
              {"checkpoint", c.source()},
              {"checkpoint file", c.path()},
              {"policy version", absl::StrCat(c.policy_version())},
              {"env steps (PPO + imitation)", absl::StrCat(c.env_steps(), " + ", c.imitation_env_steps())},
              {"episodes", absl::StrCat(r.metrics.size(), " (episode k uses seed ", r.info.seed(), " + k)")},
              {"actions", r.info.stochastic() ? "sampled from the policy" : "deterministic (the mean)"},
              {"simulator", absl::StrFormat("%d lanes, %d vehicles, density %g, %g s episodes, %g Hz policy",
                                            sim.lanes_count(), sim.vehicles_count(), sim.vehicles_density(),
                                            sim.duration_s(), sim.policy_frequency_hz())}};
  report.Table(run);
  report.Section("Driving metrics");
  HtmlTable table;
  table.caption = absl::StrFormat(
      "Means over %d episodes with 95%% intervals (t for means, logit-t for the TTC < 1 s ratio, Wilson for rates); minimum TTC "
      "capped at %g s; TTC is to the same-lane leader after each step",
      summary.episodes, summary.ttc_cap_s);
  table.header = {"metric", "mean", "95% low", "95% high", "sd", "n"};
  for (int k = 0; k < kNumMetrics; ++k) {
    const MeanCi& m = summary.metric[k];
    table.rows.push_back({MetricTitle(static_cast<Metric>(k)), Cell(m.mean), Cell(m.lo), Cell(m.hi),
                          Cell(m.sd), absl::StrCat(m.n)});
  }
  report.Table(table);
  RunResult self;
  self.label = r.info.label();
  self.episodes = r.metrics;
  const std::string fig_csv = "fig6_metrics.csv";
  if (absl::Status st = WriteFileAtomic(Path(dir, fig_csv), Figure6Csv({self}, r.ttc_cap_s)); !st.ok()) return st;
  Figure fig;
  fig.name = "metrics";
  fig.title = "Driving metrics per episode";
  fig.caption = "Box plots over the episodes (Fig. 6 for one model; compare runs with "
                "avdrl-evaluator compare).";
  fig.data_files = {fig_csv, kEpisodesFileName};
  (void)renderer.Render(dir, Figure6Script({self}, r.ttc_cap_s, fig_csv), kFigure6Size, &fig);
  report.AddFigure(fig);
  std::vector<std::pair<std::string, std::string>> links = {
      {"episodes.csv: per-episode metrics", kEpisodesFileName},
      {"summary.json", kSummaryFileName},
      {"run_info.pbtxt", kRunInfoFileName}};
  if (r.has_trace) links.push_back({"trace.pb: the attention trace (proto/eval.proto)", kTraceFileName});
  if (r.has_trace_csv) links.push_back({"trace.csv: the trace, one row per step", kTraceCsvFileName});
  report.Links(links);
  if (!r.replays.empty()) {
    report.Section("Replays");
    report.Paragraph("Chosen episodes from above, with each head's attention, the actions, speed, TTC and "
                     "reward (avdrl-evaluator render; docs/evaluator.md, \"Replays\").");
    std::vector<std::pair<std::string, std::string>> replay_links;
    for (const RunOutputs::ReplayLink& l : r.replays) {
      const std::string base = absl::StrCat(kReplayFolder, "/episode-", l.episode);
      replay_links.push_back({absl::StrCat("episode ", l.episode, ": ", l.reason), base + ".html"});
      if (l.mp4) replay_links.push_back({absl::StrCat("episode ", l.episode, " (MP4)"), base + ".mp4"});
    }
    report.Links(replay_links);
  }
  if (r.explainer != nullptr) {
    if (absl::Status st = WriteExplainability(*r.explainer, Path(dir, kExplainFolder), &renderer,
                                              &report, absl::StrCat(kExplainFolder, "/"));
        !st.ok()) {
      return st;
    }
  }
  if (absl::Status st = WriteFileAtomic(Path(dir, kReportFileName), report.Render()); !st.ok()) return st;
  if (out != nullptr) *out << SummaryTable(summary, r.info.label());
  return summary;
}

proto::RunInfo MakeRunInfo(const proto::CheckpointInfo& ckpt, const proto::SimConfig& sim,
                           const EvaluationOptions& o, int threads) {
  proto::RunInfo info;
  info.set_label(o.label.empty() ? DefaultLabel(ckpt) : o.label);
  *info.mutable_checkpoint() = ckpt;
  info.set_seed(o.seed);
  info.set_episodes(o.episodes);
  info.set_stochastic(o.stochastic);
  *info.mutable_sim() = sim;
  info.set_ttc_threshold_s(kTtcThresholdS);
  info.mutable_lane_changes()->set_reversal_window_s(o.explain_options.reversal_window_s);
  info.set_threads(threads);
  return info;
}

// The lane changes of options().chosen (--lane-change EPISODE:STEP) that no episode had, as an
// error naming each, with the lane changes its episode did have; OK when every one was found.
absl::Status MissingLaneChanges(const Explainer& ex) {
  std::vector<std::string> problems;
  for (const auto& [episode, step] : ex.options().chosen) {
    std::vector<std::string> steps;
    bool found = false;
    for (const LaneChangeEvent& e : ex.events()) {
      if (e.episode != episode) continue;
      found = found || e.change.step == step;
      steps.push_back(absl::StrCat(e.change.step));
    }
    if (found) continue;
    std::string why;
    if (episode >= ex.episodes()) {
      why = absl::StrCat("there is no episode ", episode, " (the episodes are 0 to ", ex.episodes() - 1, ")");
    } else if (steps.empty()) {
      why = absl::StrCat("episode ", episode, " has no lane change");
    } else {
      why = absl::StrCat("episode ", episode, " has no lane change at step ", step,
                         " (its lane changes are at step", steps.size() > 1 ? "s " : " ",
                         absl::StrJoin(steps, ", "), ")");
    }
    problems.push_back(absl::StrCat("--lane-change ", episode, ":", step, ": ", why));
  }
  if (problems.empty()) return absl::OkStatus();
  return absl::NotFoundError(absl::StrCat(absl::StrJoin(problems, "; "), " (every lane change is in ",
                                          kExplainFolder, "/lane_changes.csv)"));
}

}  // namespace

absl::StatusOr<std::pair<int, int>> ParseLaneChangeRef(const std::string& text) {
  std::vector<std::string> parts = absl::StrSplit(text, ':');
  int episode = 0, step = 0;
  if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], &episode) ||
      !absl::SimpleAtoi(parts[1], &step) || episode < 0 || step < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", text, "' is not a lane change: expected EPISODE:STEP (as in lane_changes.csv, step >= 1)"));
  }
  return std::make_pair(episode, step);
}

absl::StatusOr<Summary> EvaluatePolicy(const EvalPolicy& policy, const EvaluationOptions& o,
                                       const std::string& out_dir, std::ostream* out) {
  if (o.episodes < 1) return absl::InvalidArgumentError(absl::StrCat("--episodes must be >= 1, got ", o.episodes));
  if (absl::Status st = MakeDir(out_dir); !st.ok()) return st;
  const int threads = DefaultThreads(o.threads);
  RunOutputs r;
  r.info = MakeRunInfo(policy.info(), policy.sim_config(), o, threads);
  r.ttc_cap_s = o.ttc_cap_s;
  r.gnuplot = o.gnuplot;
  BatchOptions batch;
  batch.episode = EpisodeOptions{o.seed, o.stochastic};
  batch.episodes = o.episodes;
  batch.threads = threads;
  batch.stop = o.stop;
  const proto::TraceHeader header = MakeTraceHeader(policy, batch);
  std::unique_ptr<TraceWriter> writer;
  if (o.write_trace) {
    absl::StatusOr<std::unique_ptr<TraceWriter>> w = TraceWriter::Open(Path(out_dir, kTraceFileName), header);
    if (!w.ok()) return w.status();
    writer = std::move(*w);
  }
  std::optional<Explainer> explainer;
  if (o.explain) explainer.emplace(header, o.explain_options);
  const int lanes = policy.sim().lanes_count;
  const int reversal = ReversalWindowSteps(o.explain_options.reversal_window_s, policy.sim().policy_dt_s);
  ReplayChooser chooser(lanes, reversal);
  spdlog::info("evaluating {} ({}, {} parameters) on {} episodes from seed {} with {} threads{}",
               r.info.label(), policy.info().architecture(), policy.info().parameter_count(),
               o.episodes, o.seed, threads, o.stochastic ? ", stochastic actions" : "");
  ProgressBar bar(r.info.label(), o.episodes, o.progress);
  absl::Status st = RunEpisodes(
      policy, batch,
      [&](proto::EpisodeTrace ep) -> absl::Status {
        r.metrics.push_back(ComputeEpisodeMetrics(ep, lanes, reversal));
        if (explainer) explainer->AddEpisode(ep);
        chooser.Add(ep);
        return writer ? writer->Write(ep) : absl::OkStatus();
      },
      [&](int done, int) { bar.Update(done); });
  bar.Finish();
  if (!st.ok()) return st;
  if (writer) {
    if (absl::Status cst = writer->Close(); !cst.ok()) return cst;
    r.has_trace = true;
    if (o.trace_csv) {
      if (absl::Status cst = ExportTraceCsv(Path(out_dir, kTraceFileName), Path(out_dir, kTraceCsvFileName));
          !cst.ok()) {
        return cst;
      }
      r.has_trace_csv = true;
    }
  }
  r.explainer = explainer ? &*explainer : nullptr;
  const bool replayable = !o.stochastic && !(policy.scripted() && *policy.scripted() == ScriptedDriver::kRandom);
  if (o.replays && replayable) {
    const bool mp4 = o.replay_mp4 && FfmpegAvailable(o.ffmpeg);
    if (o.replay_mp4 && !mp4) spdlog::warn("ffmpeg ('{}') not found: replays without MP4", o.ffmpeg);
    for (const ReplayChoice& c : chooser.choices()) {
      absl::StatusOr<Replay> replay = RecordReplay(policy, c.seed, c.episode, r.info.label(),
                                                   o.explain_options.reversal_window_s);
      if (!replay.ok()) return replay.status();
      if (absl::Status st = WriteReplayFiles(*replay, Path(out_dir, kReplayFolder), absl::StrCat("episode-", c.episode),
                                             mp4, o.ffmpeg);
          !st.ok()) {
        return st;
      }
      r.replays.push_back({c.reason, c.episode, mp4});
    }
  }
  absl::StatusOr<Summary> summary = WriteRunOutputs(r, out_dir, out);
  if (!summary.ok() || !explainer) return summary;
  if (absl::Status missing = MissingLaneChanges(*explainer); !missing.ok()) {
    if (o.missing_lane_changes_are_errors) return missing;
    spdlog::warn("{} ({})", std::string(missing.message()), r.info.label());
  }
  return summary;
}

absl::StatusOr<std::shared_ptr<const EvalPolicy>> LoadScripted(const RunCommandOptions& o) {
  absl::StatusOr<ScriptedDriver> driver = ParseScriptedDriver(o.policy);
  if (!driver.ok()) return absl::InvalidArgumentError(absl::StrCat("--policy: ", driver.status().message()));
  proto::SimConfig sim;
  if (o.eval.sim_override) {
    sim = *o.eval.sim_override;
  } else {
    absl::StatusOr<proto::RunConfig> paper = rl::LoadPreset("paper");
    if (!paper.ok()) return paper.status();
    sim = paper->sim();
  }
  absl::StatusOr<std::shared_ptr<EvalPolicy>> p = EvalPolicy::CreateScripted(*driver, sim);
  if (!p.ok()) return p.status();
  return std::shared_ptr<const EvalPolicy>(std::move(*p));
}

absl::Status RunCommand(const RunCommandOptions& o, std::ostream* out) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out is required");
  if (o.policy.empty() == o.checkpoint.empty()) {
    return absl::InvalidArgumentError("give one of --checkpoint or --policy");
  }
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> policy;
  if (!o.policy.empty()) {
    policy = LoadScripted(o);
  } else {
    absl::StatusOr<CheckpointSource> source = ParseCheckpointSource(o.checkpoint);
    if (!source.ok()) return source.status();
    policy = LoadPolicy(*source, o.timeout, o.eval.sim_override, o.socket_setup);
  }
  if (!policy.ok()) return policy.status();
  absl::StatusOr<Summary> summary = EvaluatePolicy(**policy, o.eval, o.out_dir, out);
  if (!summary.ok()) return summary.status();
  spdlog::info("report: {}", Path(o.out_dir, kReportFileName));
  return absl::OkStatus();
}

// ---- follow -------------------------------------------------------------------------------------

std::vector<std::string> CurveColumns() {
  std::vector<std::string> cols = {"policy_version", "env_steps",  "imitation_env_steps",
                                   "total_env_steps", "phase",     "episodes"};
  for (int k = 0; k < kNumMetrics; ++k) {
    const std::string n = MetricName(static_cast<Metric>(k));
    for (const char* s : {"_mean", "_ci_low", "_ci_high"}) cols.push_back(n + s);
  }
  return cols;
}

std::vector<double> CurveRow(const proto::CheckpointInfo& c, const Summary& s) {
  std::vector<double> row = {static_cast<double>(c.policy_version()),
                             static_cast<double>(c.env_steps()),
                             static_cast<double>(c.imitation_env_steps()),
                             static_cast<double>(c.env_steps() + c.imitation_env_steps()),
                             static_cast<double>(c.phase()),
                             static_cast<double>(s.episodes)};
  for (int k = 0; k < kNumMetrics; ++k) {
    row.push_back(s.metric[k].mean);
    row.push_back(s.metric[k].lo);
    row.push_back(s.metric[k].hi);
  }
  return row;
}

namespace {

absl::Status WriteCurve(const std::string& dir, const std::vector<std::vector<double>>& rows,
                        const std::string& gnuplot) {
  std::string csv = absl::StrCat(absl::StrJoin(CurveColumns(), ","), "\n");
  for (const auto& row : rows) {
    std::vector<std::string> cells;
    for (double v : row) cells.push_back(FormatDouble17(v));
    absl::StrAppend(&csv, absl::StrJoin(cells, ","), "\n");
  }
  if (absl::Status st = WriteFileAtomic(Path(dir, kCurveFileName), csv); !st.ok()) return st;
  // Figure: four metrics against the training steps, with their intervals.
  const std::vector<std::string> cols = CurveColumns();
  auto col = [&](const std::string& name) {
    return static_cast<int>(std::find(cols.begin(), cols.end(), name) - cols.begin()) + 1;
  };
  std::string gp = "reset\nset datafile separator ','\nset datafile columnheaders\n"
                   "set grid lc rgb '#dddddd'\nunset key\nset xlabel 'environment steps (PPO + imitation)'\n"
                   "set multiplot layout 2,2 title 'Evaluation curve'\n";
  for (Metric m : {Metric::kReturn, Metric::kCrashRate, Metric::kTtcBelow1s, Metric::kMeanSpeed}) {
    const std::string n = MetricName(m);
    absl::StrAppend(&gp, "set title ", GnuplotQuote(MetricTitle(m)), "\nplot 'curve.csv' using ",
                    col("total_env_steps"), ":", col(n + "_mean"), ":", col(n + "_ci_low"), ":",
                    col(n + "_ci_high"), " with yerrorlines pt 7 lw 2 lc rgb '#2b5b84'\n");
  }
  gp += "unset multiplot\n";
  FigureRenderer renderer(gnuplot);
  Figure fig;
  fig.name = "curve";
  fig.title = "Evaluation curve";
  fig.caption = "Mean per evaluated checkpoint with its 95% interval.";
  fig.data_files = {kCurveFileName};
  (void)renderer.Render(dir, gp, kCurveSize, &fig);
  HtmlReport report("avdrl evaluation curve");
  report.AddFigure(fig);
  HtmlTable t;
  t.header = {"policy version", "env steps", "episodes", "return", "crash rate", "TTC < 1 s ratio",
              "average speed (m/s)", "distance (m)"};
  std::vector<std::pair<std::string, std::string>> links;
  for (const auto& row : rows) {
    auto v = [&](const std::string& name) { return row[col(name) - 1]; };
    t.rows.push_back({absl::StrCat(static_cast<int64_t>(v("policy_version"))),
                      absl::StrCat(static_cast<int64_t>(v("total_env_steps"))),
                      absl::StrCat(static_cast<int64_t>(v("episodes"))), Cell(v("episode_return_mean")),
                      Cell(v("crash_rate_mean")), Cell(v("ttc_below_1s_ratio_mean")),
                      Cell(v("mean_speed_mps_mean")), Cell(v("distance_m_mean"))});
    const std::string sub = absl::StrCat("v", static_cast<int64_t>(v("policy_version")));
    links.push_back({absl::StrCat("checkpoint version ", sub.substr(1)), sub + "/index.html"});
  }
  report.Table(t);
  report.Section("Per-checkpoint reports");
  report.Links(links);
  return WriteFileAtomic(Path(dir, kReportFileName), report.Render());
}

// Waits `d`, returning early (true) when a stop is requested.
bool SleepUnlessStopped(std::chrono::milliseconds d, const std::atomic<bool>* stop) {
  const auto until = std::chrono::steady_clock::now() + d;
  while (std::chrono::steady_clock::now() < until) {
    if (stop != nullptr && stop->load()) return true;
    std::this_thread::sleep_for(std::min<std::chrono::milliseconds>(
        kStopPoll, std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now()) +
                       std::chrono::milliseconds(1)));
  }
  return stop != nullptr && stop->load();
}

}  // namespace

absl::StatusOr<RunDirCheckpoints> ListRunDirCheckpoints(const std::string& run_dir) {
  RunDirCheckpoints r;
  const rl::CheckpointStore store(Path(run_dir, "checkpoints"), /*keep=*/1);  // for its names only
  std::map<int64_t, std::string> files;
  for (int64_t v : store.List()) files[v] = store.NumberedPath(v);
  std::error_code ec;
  if (std::filesystem::exists(store.LatestPath(), ec)) {
    absl::StatusOr<proto::Checkpoint> latest = ReadCheckpointFile(store.LatestPath());
    if (latest.ok()) {
      const proto::TrainingCounters& c = latest->counters();
      r.latest_version = c.policy_version();
      r.complete = c.phase() == proto::PHASE_PPO && c.env_steps() >= latest->config().train().total_env_steps();
      files.emplace(c.policy_version(), store.LatestPath());  // a numbered file of it wins
    } else if (!absl::IsNotFound(latest.status())) {
      return latest.status();
    }
  }
  r.files.assign(files.begin(), files.end());
  return r;
}

absl::Status FollowCommand(const FollowCommandOptions& o, std::ostream* out) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out is required");
  absl::StatusOr<CheckpointSource> source = ParseCheckpointSource(o.learner);
  if (!source.ok()) return source.status();
  if (!source->from_learner) {
    return absl::InvalidArgumentError(absl::StrCat("--follow needs a learner address tcp://HOST:PORT, got '",
                                                   o.learner, "'"));
  }
  if (absl::Status st = MakeDir(o.out_dir); !st.ok()) return st;
  // A previous follower's curve: keep its rows, skip its versions.
  std::vector<std::vector<double>> rows;
  std::set<int64_t> evaluated;
  const std::string curve_path = Path(o.out_dir, kCurveFileName);
  std::error_code ec;
  if (std::filesystem::exists(curve_path, ec)) {
    absl::StatusOr<CsvTable> old = ReadNumericCsv(curve_path, /*has_header=*/true);
    if (!old.ok()) return old.status();
    if (old->header != CurveColumns()) {
      return absl::FailedPreconditionError(absl::StrCat(
          "'", curve_path, "' has other columns than this evaluator writes; use another --out"));
    }
    for (auto& row : old->rows) {
      evaluated.insert(static_cast<int64_t>(row[0]));
      rows.push_back(std::move(row));
    }
    spdlog::info("continuing {} ({} checkpoints already evaluated)", curve_path, rows.size());
  }
  service::ControlClient client(source->endpoint, o.socket_setup);
  int new_evaluations = 0;
  auto last_new = std::chrono::steady_clock::now();
  std::string last_problem;
  auto warn_once = [&](const std::string& problem) {  // once per kind of problem
    if (problem != last_problem) spdlog::warn("{}", problem);
    last_problem = problem;
  };
  // Set when the follower has to stop (cancelled, max_checkpoints reached).
  bool stop = false;
  auto stopping = [&] { return stop || (o.eval.stop != nullptr && o.eval.stop->load()); };
  // Evaluates one checkpoint into v<VERSION>/ and adds its row to the curve, unless its version
  // is in the curve already.
  auto evaluate = [&](proto::Checkpoint checkpoint, const std::string& what, const std::string& source_text,
                      const std::string& path) -> absl::Status {
    const int64_t got = checkpoint.counters().policy_version();
    if (evaluated.count(got) > 0) return absl::OkStatus();
    absl::StatusOr<std::shared_ptr<EvalPolicy>> policy =
        EvalPolicy::Create(std::move(checkpoint), what, o.eval.sim_override);
    if (!policy.ok()) return policy.status();
    (*policy)->mutable_info()->set_source(source_text);
    (*policy)->mutable_info()->set_path(path);
    const std::string sub = Path(o.out_dir, absl::StrCat("v", got));
    absl::StatusOr<Summary> summary = EvaluatePolicy(**policy, o.eval, sub, out);
    if (absl::IsCancelled(summary.status())) {
      stop = true;
      return absl::OkStatus();
    }
    if (!summary.ok()) return summary.status();
    rows.push_back(CurveRow((*policy)->info(), *summary));
    evaluated.insert(got);
    // Version order, also when a run dir's file fills a gap the learner's status left.
    std::stable_sort(rows.begin(), rows.end(),
                     [](const std::vector<double>& a, const std::vector<double>& b) { return a[0] < b[0]; });
    if (absl::Status st = WriteCurve(o.out_dir, rows, o.eval.gnuplot); !st.ok()) return st;
    spdlog::info("curve: {} checkpoints in {}", rows.size(), curve_path);
    ++new_evaluations;
    last_new = std::chrono::steady_clock::now();
    if (o.max_checkpoints > 0 && new_evaluations >= o.max_checkpoints) stop = true;
    return absl::OkStatus();
  };
  // Pulls the checkpoint of `version` (nullopt: the latest) from the learner and evaluates it;
  // sets *unanswered when the pull failed otherwise than with "pruned" (the round ends there).
  auto pull = [&](std::optional<int64_t> version, bool* unanswered) -> absl::Status {
    absl::StatusOr<proto::CheckpointReply> reply = PullCheckpoint(&client, version, o.timeout);
    if (!reply.ok()) {
      if (version.has_value() && absl::IsNotFound(reply.status())) {
        spdlog::warn("checkpoint version {} was pruned by the learner before it was evaluated", *version);
        return absl::OkStatus();
      }
      warn_once(std::string(reply.status().message()));
      *unanswered = true;
      return absl::OkStatus();
    }
    last_problem.clear();
    const int64_t got = reply->checkpoint().counters().policy_version();
    const std::string what = absl::StrCat("checkpoint version ", got, " from ", source->endpoint);
    return evaluate(std::move(*reply->mutable_checkpoint()), what, o.learner, reply->path());
  };
  // The run dir's checkpoint files not in the curve yet, oldest first; *complete when every one
  // is evaluated and latest.pb shows the run complete.
  auto from_files = [&](bool* complete) -> absl::Status {
    absl::StatusOr<RunDirCheckpoints> files = ListRunDirCheckpoints(o.run_dir);
    if (!files.ok()) return files.status();
    for (const auto& [version, path] : files->files) {
      if (evaluated.count(version) > 0) continue;
      absl::StatusOr<proto::Checkpoint> ckpt = ReadCheckpointFile(path);
      if (absl::IsNotFound(ckpt.status())) continue;  // pruned since it was listed
      if (!ckpt.ok()) return ckpt.status();
      spdlog::info("evaluating {} (checkpoint version {}) from the run dir", path, version);
      if (absl::Status st = evaluate(std::move(*ckpt), absl::StrCat("checkpoint file '", path, "'"), path, path);
          !st.ok()) {
        return st;
      }
      if (stopping()) return absl::OkStatus();
    }
    *complete = files->complete;
    return absl::OkStatus();
  };
  // One round: the checkpoints to evaluate (from the learner's status), evaluated oldest first,
  // then, with a run dir and a learner that is done or silent, the run dir's files; sets *done
  // when the follower has evaluated the run's last checkpoint.
  auto round = [&](bool* done) -> absl::Status {
    proto::Envelope req;
    req.mutable_get_status();
    absl::StatusOr<proto::Envelope> status = client.Request(std::move(req), o.timeout);
    bool unanswered =
        !status.ok() && (absl::IsUnavailable(status.status()) || absl::IsDeadlineExceeded(status.status()));
    const bool have_status = status.ok() && status->has_status();
    if (unanswered) {
      warn_once(absl::StrCat("no status reply from the learner at ", source->endpoint, " within ",
                             o.timeout.count(), " ms; is it running?",
                             o.run_dir.empty() ? "" : absl::StrCat(" (reading ", o.run_dir, "/checkpoints)")));
    } else {
      // Every checkpoint the learner wrote since the last one evaluated, oldest first, as long as
      // it still keeps them; at the start (nothing evaluated yet) or from a learner that does not
      // list its checkpoints, the latest.
      std::vector<std::optional<int64_t>> todo;
      if (have_status && !evaluated.empty()) {
        for (int64_t v : status->status().checkpoint_versions()) {
          if (v > *evaluated.rbegin()) todo.emplace_back(v);
        }
      }
      if (todo.empty()) todo.emplace_back(std::nullopt);
      for (const std::optional<int64_t>& v : todo) {
        if (absl::Status st = pull(v, &unanswered); !st.ok()) return st;
        if (stopping()) return absl::OkStatus();
        if (unanswered) break;
      }
    }
    const bool learner_done = have_status && status->status().done();
    bool complete = false;
    if (!o.run_dir.empty() && (unanswered || learner_done)) {
      if (absl::Status st = from_files(&complete); !st.ok()) return st;
      if (stopping()) return absl::OkStatus();
    }
    if (!o.stop_when_done) return absl::OkStatus();
    if (learner_done && evaluated.count(status->status().last_checkpoint_version()) > 0) {
      spdlog::info("the learner is done and its last checkpoint (version {}) is evaluated",
                   status->status().last_checkpoint_version());
      *done = true;
    } else if (complete) {
      spdlog::info("the run in {} is complete and its checkpoints are evaluated (last version {})", o.run_dir,
                   evaluated.empty() ? -1 : *evaluated.rbegin());
      *done = true;
    }
    return absl::OkStatus();
  };
  while (!stopping()) {
    bool done = false;
    if (absl::Status st = round(&done); !st.ok()) return st;
    if (stop || done) break;
    if (o.idle_timeout.count() > 0 && std::chrono::steady_clock::now() - last_new > o.idle_timeout) {
      spdlog::info("no new checkpoint for {} ms: stopping", o.idle_timeout.count());
      break;
    }
    if (SleepUnlessStopped(o.poll, o.eval.stop)) break;
  }
  return absl::OkStatus();
}

// ---- explain, compare ---------------------------------------------------------------------------

absl::Status ExplainCommand(const ExplainCommandOptions& o, std::ostream* out) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out is required");
  const std::string path = ResolveTracePath(o.trace);
  absl::StatusOr<std::unique_ptr<TraceReader>> reader = TraceReader::Open(path);
  if (!reader.ok()) return reader.status();
  if (absl::Status st = MakeDir(o.out_dir); !st.ok()) return st;
  const proto::TraceHeader& h = (*reader)->header();
  EvaluationOptions eo;
  eo.seed = h.seed();
  eo.episodes = h.episodes();
  eo.stochastic = h.stochastic();
  eo.explain_options = o.explain;
  RunOutputs r;
  r.info = MakeRunInfo(h.checkpoint(), h.sim(), eo, 0);
  r.ttc_cap_s = o.ttc_cap_s;
  r.gnuplot = o.gnuplot;
  Explainer explainer(h, o.explain);
  const int reversal = ReversalWindowSteps(o.explain.reversal_window_s, h.policy_dt_s());
  proto::EpisodeTrace ep;
  while (true) {
    absl::StatusOr<bool> more = (*reader)->Next(&ep);
    if (!more.ok()) return more.status();
    if (!*more) break;
    r.metrics.push_back(ComputeEpisodeMetrics(ep, h.sim().lanes_count(), reversal));
    explainer.AddEpisode(ep);
  }
  r.explainer = &explainer;
  absl::StatusOr<Summary> summary = WriteRunOutputs(r, o.out_dir, out);
  if (!summary.ok()) return summary.status();
  spdlog::info("report: {}", Path(o.out_dir, kReportFileName));
  return MissingLaneChanges(explainer);
}

absl::Status StudyCommand(const StudyCommandOptions& o, std::ostream* out) {
  if (o.run_dirs.empty()) return absl::InvalidArgumentError("study needs run folders named <model>-s<seed>");
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out is required");
  std::vector<RunResult> runs;
  for (const std::string& d : o.run_dirs) {
    absl::StatusOr<RunResult> r = LoadRunResult(d);
    if (!r.ok()) return r.status();
    // The folder's name is the run's name in a study (its label may be anything).
    r->label = std::filesystem::path(d).lexically_normal().filename().string();
    if (r->label.empty()) r->label = std::filesystem::path(d).lexically_normal().parent_path().filename().string();
    runs.push_back(std::move(*r));
  }
  absl::StatusOr<std::vector<StudyModel>> models = GroupBySeed(std::move(runs));
  if (!models.ok()) return models.status();
  std::optional<RunResult> idm;
  if (!o.idm_dir.empty()) {
    absl::StatusOr<RunResult> r = LoadRunResult(o.idm_dir);
    if (!r.ok()) return r.status();
    idm = std::move(*r);
  }
  FigureRenderer renderer(o.gnuplot);
  std::string table;
  if (absl::Status st = WriteStudy(*models, idm, o.out_dir, o.study, &renderer, &table); !st.ok()) return st;
  if (out != nullptr) *out << table;
  spdlog::info("report: {}", Path(o.out_dir, kReportFileName));
  return absl::OkStatus();
}

absl::Status CompareCommand(const CompareCommandOptions& o, std::ostream* out) {
  if (o.run_dirs.empty()) return absl::InvalidArgumentError("compare needs at least one run folder");
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out is required");
  std::vector<RunResult> runs;
  for (const std::string& d : o.run_dirs) {
    absl::StatusOr<RunResult> r = LoadRunResult(d);
    if (!r.ok()) return r.status();
    runs.push_back(std::move(*r));
  }
  FigureRenderer renderer(o.gnuplot);
  std::string table;
  if (absl::Status st = WriteComparison(std::move(runs), o.out_dir, o.compare, &renderer, &table); !st.ok()) {
    return st;
  }
  if (out != nullptr) *out << table;
  spdlog::info("report: {}", Path(o.out_dir, kReportFileName));
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
