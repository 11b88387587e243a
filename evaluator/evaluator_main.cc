// avdrl-evaluator: evaluates checkpoints on fixed seeds, records attention traces and writes the
// paper's metrics and explainability reports. docs/evaluator.md.
//
//   avdrl-evaluator run --checkpoint PATH|tcp://HOST:PORT[@latest|@VERSION] --out DIR [...]
//   avdrl-evaluator run --follow tcp://HOST:PORT [--run-dir RUN_DIR] --out DIR [...]
//   avdrl-evaluator run --policy idm|random [--sim-config SIM.pbtxt] --out DIR [...]
//   avdrl-evaluator explain --trace DIR|FILE --out DIR
//   avdrl-evaluator compare DIR1 DIR2 ... --out DIR
//   avdrl-evaluator study MODEL-s0 MODEL-s1 ... [--idm DIR] --out DIR
//   avdrl-evaluator trace-csv --trace DIR|FILE --out FILE.csv
//   avdrl-evaluator causal (--data X.csv | --corr R.csv --n N [--names A,B,...]) --out DIR
//   avdrl-evaluator causal --temporal --series X.csv --window W --out DIR
//   avdrl-evaluator causal --trace DIR|FILE [--head 1] --out DIR
//   avdrl-evaluator intervene --checkpoint FILE --trace DIR|FILE --out DIR [...]
//   avdrl-evaluator render (--checkpoint FILE | --policy idm) (--trace DIR|FILE --episode K | --seed S) --out DIR [--mp4]
#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "common/util/proto_io.h"
#include "common/service/endpoint.h"
#include "common/service/curve_keys.h"
#include "evaluator/causal_subcommand.h"
#include "evaluator/commands.h"
#include "evaluator/curves.h"
#include "evaluator/intervene.h"
#include "evaluator/replay.h"
#include "evaluator/trace_io.h"
#include "spdlog/sinks/stdout_color_sinks.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop = true; }

std::chrono::milliseconds Ms(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000));
}

int Report(const absl::Status& st) {
  if (st.ok()) return 0;
  if (absl::IsCancelled(st)) {
    std::cerr << "avdrl-evaluator: stopped: " << st.message() << "\n";
    return 130;
  }
  std::cerr << "avdrl-evaluator: error: " << st.ToString() << "\n";
  return 1;
}

void AddExplainOptions(CLI::App* cmd, avdrl::evaluator::ExplainOptions* e,
                       std::vector<std::string>* lane_changes) {
  cmd->add_option("--reversal-window-s", e->reversal_window_s,
                  "a lane change reversed within this many seconds counts as none")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--spatial-window-s", e->spatial_window_s,
                  "seconds before each lane change in the spatial analysis")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--before-s", e->temporal_before_s, "temporal plots: seconds before the point")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--after-s", e->temporal_after_s, "temporal plots: seconds after the point")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--distance-bins", e->distance_bins, "spatial histogram bins on the distance")
      ->capture_default_str()->check(CLI::Range(1, 1000));
  cmd->add_option("--weight-bins", e->weight_bins, "spatial histogram bins on the weight")
      ->capture_default_str()->check(CLI::Range(1, 1000));
  cmd->add_option("--lane-change", *lane_changes,
                  "EPISODE:STEP of a lane change to plot over time (repeatable; default: the first "
                  "of each subtype; see explain/lane_changes.csv)");
}

absl::Status ParseLaneChanges(const std::vector<std::string>& refs,
                              avdrl::evaluator::ExplainOptions* e) {
  for (const std::string& r : refs) {
    absl::StatusOr<std::pair<int, int>> p = avdrl::evaluator::ParseLaneChangeRef(r);
    if (!p.ok()) return p.status();
    e->chosen.push_back(*p);
  }
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  namespace ev = avdrl::evaluator;
  spdlog::set_default_logger(spdlog::stderr_color_mt("evaluator"));
  spdlog::set_pattern("[%H:%M:%S.%e] [evaluator] [%l] %v");

  CLI::App app{"avdrl-evaluator: evaluate driving policies on fixed seeds, record attention traces, "
               "and write the paper's metrics and explainability reports (docs/evaluator.md)"};
  app.require_subcommand(1);

  // run
  ev::RunCommandOptions run;
  ev::FollowCommandOptions follow;
  std::string follow_endpoint, sim_config_path;
  double timeout_s = 10, poll_s = 10, idle_timeout_s = 0;
  bool quiet = false, no_trace = false, no_explain = false, follow_traces = false,
       keep_following = false;
  std::vector<std::string> run_lane_changes;
  CLI::App* run_cmd = app.add_subcommand(
      "run", "evaluate one checkpoint (file or learner), or follow a learner's checkpoints");
  auto* ckpt_opt = run_cmd->add_option(
      "--checkpoint", run.checkpoint,
      "checkpoint file, or tcp://LEARNER:PORT[@latest|@VERSION] (the learner's control socket)");
  auto* follow_opt = run_cmd->add_option(
      "--follow", follow_endpoint,
      "tcp://LEARNER:PORT: evaluate every new checkpoint and append it to DIR/curve.csv");
  auto* policy_opt = run_cmd->add_option(
      "--policy", run.policy,
      "evaluate a scripted ego instead of a checkpoint: idm (IDM throttle, lane keeping, no lane "
      "changes) or random; in --sim-config, or the paper's highway (preset paper) without it");
  ckpt_opt->excludes(follow_opt);
  policy_opt->excludes(ckpt_opt)->excludes(follow_opt);
  run_cmd->add_option("--out", run.out_dir, "output folder")->required();
  run_cmd->add_option("--episodes", run.eval.episodes, "episodes per checkpoint")
      ->capture_default_str()->check(CLI::Range(1, 1000000));
  run_cmd->add_option("--seed", run.eval.seed, "episode k uses seed S + k")->capture_default_str();
  run_cmd->add_flag("--stochastic", run.eval.stochastic,
                    "sample actions from the policy instead of taking its mean");
  run_cmd->add_option("--threads", run.eval.threads, "worker threads (0: all cores)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  run_cmd->add_option("--label", run.eval.label, "the model's name in reports (default: from the checkpoint)");
  run_cmd->add_option("--sim-config", sim_config_path,
                      "evaluate in this SimConfig (text proto) instead of the checkpoint's");
  run_cmd->add_option("--timeout-s", timeout_s, "deadline of each request to the learner")
      ->capture_default_str()->check(CLI::PositiveNumber);
  run_cmd->add_option("--ttc-cap-s", run.eval.ttc_cap_s, "cap on the minimum TTC in summaries and plots")
      ->capture_default_str()->check(CLI::PositiveNumber);
  run_cmd->add_flag("--no-trace", no_trace, "do not write trace.pb");
  run_cmd->add_flag("--trace-csv", run.eval.trace_csv, "also export the trace as trace.csv");
  bool no_replays = false;
  run_cmd->add_flag("--no-replays", no_replays,
                    "no replays/ (by default the first lane change of each subtype and the first crash are replayed)");
  run_cmd->add_flag("--replay-mp4", run.eval.replay_mp4, "also an MP4 of each replay (ffmpeg)");
  run_cmd->add_flag("--no-explain", no_explain, "skip the explainability analyses");
  run_cmd->add_flag("--quiet", quiet, "no progress bar");
  run_cmd->add_option("--gnuplot", run.eval.gnuplot, "gnuplot executable (default: $AVDRL_GNUPLOT or gnuplot)");
  run_cmd->add_option("--poll-s", poll_s, "--follow: seconds between polls")
      ->capture_default_str()->check(CLI::PositiveNumber);
  run_cmd->add_option("--max-checkpoints", follow.max_checkpoints,
                      "--follow: stop after this many new checkpoints (0: no limit)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  run_cmd->add_option("--idle-timeout-s", idle_timeout_s,
                      "--follow: stop after this long without a new checkpoint (0: never)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  run_cmd->add_flag("--follow-traces", follow_traces,
                    "--follow: write traces and explainability for every checkpoint (default: metrics only)");
  run_cmd->add_flag("--keep-following", keep_following,
                    "--follow: keep polling after the learner reports that it is done");
  run_cmd->add_option("--run-dir", follow.run_dir,
                      "--follow: the learner's run dir, readable here: once the learner is done or "
                      "no longer answers (it exits when training is done), also evaluate the files "
                      "of DIR/checkpoints/ not yet in the curve, and stop when latest.pb shows the run "
                      "complete")
      ->needs(follow_opt);
  std::string curve_key, curve_server_key;
  auto* ckey = run_cmd->add_option("--curve-secret-key", curve_key,
                                   "this client's CURVE key pair (NAME.key from avdrl-keygen), for a "
                                   "learner with CURVE")
                   ->check(CLI::ExistingFile);
  auto* cserver = run_cmd->add_option("--curve-server-key", curve_server_key,
                                      "the learner's public key (learner.pub)")
                      ->check(CLI::ExistingFile);
  ckey->needs(cserver);
  cserver->needs(ckey);
  AddExplainOptions(run_cmd, &run.eval.explain_options, &run_lane_changes);

  // explain
  ev::ExplainCommandOptions explain;
  std::vector<std::string> explain_lane_changes;
  CLI::App* explain_cmd = app.add_subcommand(
      "explain", "the explainability report (Figs. 7, 8, head summaries) of a recorded trace");
  explain_cmd->add_option("--trace", explain.trace, "a run folder (its trace.pb) or a trace file")->required();
  explain_cmd->add_option("--out", explain.out_dir, "output folder")->required();
  explain_cmd->add_option("--ttc-cap-s", explain.ttc_cap_s, "cap on the minimum TTC in summaries")
      ->capture_default_str()->check(CLI::PositiveNumber);
  explain_cmd->add_option("--gnuplot", explain.gnuplot, "gnuplot executable");
  AddExplainOptions(explain_cmd, &explain.explain, &explain_lane_changes);

  // compare
  ev::CompareCommandOptions compare;
  CLI::App* compare_cmd = app.add_subcommand(
      "compare", "models side by side on the same seeds (Fig. 6, paired differences)");
  compare_cmd->add_option("runs", compare.run_dirs,
                          "run folders (the first is the reference of the paired differences)")
      ->required();
  compare_cmd->add_option("--out", compare.out_dir, "output folder")->required();
  compare_cmd->add_option("--labels", compare.compare.labels, "names of the runs, in order")->delimiter(',');
  compare_cmd->add_option("--ttc-cap-s", compare.compare.ttc_cap_s, "cap on the minimum TTC")
      ->capture_default_str()->check(CLI::PositiveNumber);
  compare_cmd->add_option("--gnuplot", compare.gnuplot, "gnuplot executable");

  // study
  ev::StudyCommandOptions study;
  CLI::App* study_cmd = app.add_subcommand(
      "study", "several models on several seeds each: means over seeds with intervals, differences to the first "
               "model by Welch's test over seeds, Figure 6 with the seed means (docs/evaluator.md, \"Studies\")");
  study_cmd->add_option("runs", study.run_dirs,
                        "evaluation folders named <model>-s<seed> (the first model is the reference)")
      ->required();
  study_cmd->add_option("--idm", study.idm_dir, "the scripted IDM ego's evaluation folder (same episodes)");
  study_cmd->add_option("--out", study.out_dir, "output folder")->required();
  study_cmd->add_option("--ttc-cap-s", study.study.ttc_cap_s, "cap on the minimum TTC")
      ->capture_default_str()->check(CLI::PositiveNumber);
  study_cmd->add_option("--bootstrap-replicates", study.study.bootstrap_replicates,
                        "draws of the hierarchical bootstrap (rates and ratios)")
      ->capture_default_str()->check(CLI::Range(100, 1000000));
  study_cmd->add_option("--bootstrap-seed", study.study.bootstrap_seed, "its random seed")->capture_default_str();
  study_cmd->add_option("--runs-root", study.study.runs_root,
                        "the training run folders' parent (RUNS_ROOT/<model>-s<seed>/metrics.csv): adds the "
                        "training return over seeds and every pair of models by Welch's test");
  study_cmd->add_option("--gnuplot", study.gnuplot, "gnuplot executable");

  // curves
  ev::CurvesOptions curves;
  double curves_watch_s = 0;
  CLI::App* curves_cmd = app.add_subcommand(
      "curves", "learning curves of several runs (metrics.csv), seeds of one config as mean and band");
  curves_cmd->add_option("runs", curves.run_dirs, "run folders (each with metrics.csv and config.pbtxt)")
      ->required();
  curves_cmd->add_option("--out", curves.out_dir, "output folder (index.html, figures/, runs.csv)")->required();
  curves_cmd->add_option("--columns", curves.columns,
                         "metrics.csv columns to draw (default: return, crash and off-road rates, distance, "
                         "losses, KL, entropy, explained variance, imitation loss, steps/s, lag)")
      ->delimiter(',');
  curves_cmd->add_option("--watch", curves_watch_s, "redraw every this many seconds until Ctrl-C (runs still training)")
      ->check(CLI::NonNegativeNumber);
  curves_cmd->add_option("--gnuplot", curves.gnuplot, "gnuplot executable");

  // trace-csv
  std::string csv_trace, csv_out;
  CLI::App* csv_cmd = app.add_subcommand("trace-csv", "export a trace as CSV, one row per step");
  csv_cmd->add_option("--trace", csv_trace, "a run folder (its trace.pb) or a trace file")->required();
  csv_cmd->add_option("--out", csv_out, "the CSV file to write")->required();

  // causal: every value is taken as text and checked by CausalCommand, so that its errors exit
  // with status 1 and a message like the other commands' errors.
  ev::CausalCommandFlags causal;
  CLI::App* causal_cmd = app.add_subcommand(
      "causal", "causal discovery (ICD, TS-ICD): on a data, correlation or series CSV, or the "
                "paper's analysis of an attention trace (Figs. 9, 10)");
  auto text_option = [&](const char* name, const char* value, std::optional<std::string>* field,
                         const char* help) {
    causal_cmd->add_option_function<std::string>(
        name, [field](const std::string& v) { *field = v; }, help)->type_name(value);
  };
  text_option("--data", "X.csv", &causal.data, "a header row of node names, one sample per row (Pearson)");
  text_option("--corr", "R.csv", &causal.corr, "a correlation matrix, numbers only, one row per line");
  text_option("--n", "N", &causal.n, "with --corr: the number of samples behind R");
  text_option("--names", "A,B,...", &causal.names, "with --corr: the node names (default X0,X1,...)");
  causal_cmd->add_flag("--temporal", causal.temporal, "TS-ICD on --series with --window");
  text_option("--series", "X.csv", &causal.series,
              "with --temporal: a header of variable names, one time step per row");
  text_option("--window", "W", &causal.window,
              "with --temporal: W >= 2 time slices (nodes NAME_t, NAME_t-1, ...)");
  text_option("--trace", "DIR|FILE", &causal.trace,
              "a run folder (its trace.pb) or a trace file: ICD and TS-ICD per lane-change subtype");
  text_option("--head", "H", &causal.head, "with --trace: the attention head, 1-based (default 1, as the paper)");
  text_option("--correlation", "KIND", &causal.correlation,
              "with --trace: attention (K = A A^T, the paper's; default) or pearson");
  text_option("--spatial-window-s", "S", &causal.spatial_window_s,
              "with --trace: seconds before each lane change in the spatial analysis (default 10)");
  text_option("--temporal-step-s", "S", &causal.temporal_step_s,
              "with --trace: seconds from t-2 to t-1 (the lane-change point) and to t (default 5)");
  text_option("--reversal-window-s", "S", &causal.reversal_window_s,
              "with --trace: a lane change reversed within this many seconds counts as none (default 2)");
  text_option("--alpha", "A", &causal.alpha, "independent iff the CI test's p-value > A (default 0.01)");
  text_option("--dot", "PROGRAM", &causal.dot, "the Graphviz binary (default dot)");
  text_option("--out", "DIR", &causal.out, "output folder");
  causal_cmd->footer(
      "Forms:\n"
      "  causal (--data X.csv | --corr R.csv --n N [--names A,B,...]) [--alpha 0.01] --out DIR\n"
      "  causal --temporal --series X.csv --window W [--alpha 0.01] --out DIR\n"
      "  causal --trace RUN_DIR|TRACE.pb [--head 1] [--alpha 0.01] --out DIR\n"
      "Files: pag.csv, pag.txt, pag.dot, pag.svg, tests.json (docs/causal.md); --trace writes them "
      "per subtype with index.html (docs/evaluator.md, \"Causality\").");

  // intervene
  ev::InterveneCommandOptions intervene;
  std::vector<std::string> intervene_kinds;
  bool intervene_quiet = false;
  CLI::App* intervene_cmd = app.add_subcommand(
      "intervene", "test causal claims by intervention: branch the simulator before every lane change of "
                   "a trace, change one neighbour (remove, move, speed, freeze), let the same policy drive "
                   "on, and judge the trace's ICD edges at the ego (docs/causal.md)");
  auto& io = intervene.intervene;
  intervene_cmd->add_option("--checkpoint", intervene.checkpoint, "the checkpoint file that recorded the trace")
      ->required();
  intervene_cmd->add_option("--trace", intervene.trace, "a run folder (its trace.pb) or a trace file")->required();
  intervene_cmd->add_option("--out", intervene.out_dir, "output folder (inside the run folder: linked from its report)")
      ->required();
  intervene_cmd->add_option("--offsets-s", io.offsets_s, "seconds before the lane-change point to branch at")
      ->delimiter(',')->capture_default_str();
  intervene_cmd->add_option("--kinds", intervene_kinds,
                            "interventions: remove, closer, further, slower, faster, freeze (default: all)")
      ->delimiter(',');
  intervene_cmd->add_option("--shift-m", io.params.shift_m, "closer/further: metres along the road")
      ->capture_default_str();
  intervene_cmd->add_option("--speed-delta-mps", io.params.speed_delta_mps, "slower/faster: m/s")
      ->capture_default_str();
  intervene_cmd->add_option("--min-gap-m", io.params.min_gap_m,
                            "a moved vehicle keeps this bumper-to-bumper gap, else the move is infeasible")
      ->capture_default_str();
  intervene_cmd->add_option("--after-s", io.after_s, "a branch runs to the original point + this")
      ->capture_default_str();
  intervene_cmd->add_option("--window-s", io.window_s, "actions and attention compared over this after the branch point")
      ->capture_default_str();
  intervene_cmd->add_option("--shift-tolerance-s", io.shift_tolerance_s,
                            "a lane change moved by at least this counts as delayed or advanced")
      ->capture_default_str();
  intervene_cmd->add_option("--reversal-window-s", io.reversal_window_s,
                            "a lane change reversed within this many seconds counts as none")
      ->capture_default_str();
  intervene_cmd->add_option("--max-lane-changes", io.max_lane_changes, "branch only the first N (0: all)")
      ->capture_default_str();
  intervene_cmd->add_option("--threads", io.threads, "worker threads (0: all cores)")->capture_default_str();
  intervene_cmd->add_option("--icd-head", io.icd_heads, "heads whose spatial ICD is judged (repeatable; default all)");
  intervene_cmd->add_option("--icd-alpha", io.icd_alpha, "ICD's alpha")->capture_default_str();
  intervene_cmd->add_option("--icd-spatial-window-s", io.icd_spatial_window_s, "ICD's window before each lane change")
      ->capture_default_str();
  intervene_cmd->add_option("--verdict-offset-s", io.verdict_offset_s, "the offset whose branches decide the verdicts")
      ->capture_default_str();
  intervene_cmd->add_option("--effect-threshold", io.effect_threshold,
                            "an effect: some intervention's 95% interval of P(changed) lies above this")
      ->capture_default_str();
  intervene_cmd->add_option("--min-branches", io.min_branches, "fewer feasible branches of a slot: untested")
      ->capture_default_str();
  intervene_cmd->add_option("--gnuplot", intervene.gnuplot, "gnuplot executable");
  intervene_cmd->add_option("--dot", intervene.dot_program, "the Graphviz binary")->capture_default_str();
  intervene_cmd->add_flag("--quiet", intervene_quiet, "no progress bar");

  // render
  ev::RenderCommandOptions render;
  std::string render_sim_config;
  int render_episode = 0;
  uint64_t render_seed = 0;
  CLI::App* render_cmd = app.add_subcommand(
      "render", "replay one episode from above with the attention, actions, speed, TTC and reward: a "
                "self-contained HTML player and, with --mp4, a video (docs/evaluator.md, \"Replays\")");
  auto* render_ckpt = render_cmd->add_option("--checkpoint", render.checkpoint, "the checkpoint file to drive");
  auto* render_policy = render_cmd->add_option("--policy", render.policy, "a scripted driver instead: idm");
  render_ckpt->excludes(render_policy);
  render_cmd->add_option("--sim-config", render_sim_config, "simulator config (default: the trace's or the checkpoint's)");
  auto* render_trace = render_cmd->add_option("--trace", render.trace,
                                              "a run folder (its trace.pb) or a trace file: replay --episode of it");
  auto* render_ep = render_cmd->add_option("--episode", render_episode, "the trace's episode (or the page's number with --seed)");
  auto* render_seed_opt = render_cmd->add_option("--seed", render_seed, "the episode's seed (without --trace)");
  render_trace->excludes(render_seed_opt);
  render_cmd->add_option("--out", render.out_dir, "output folder: episode-<K>.html (+ .mp4)")->required();
  render_cmd->add_flag("--mp4", render.mp4, "also write an MP4 (ffmpeg)");
  render_cmd->add_option("--ffmpeg", render.ffmpeg, "the ffmpeg executable")->capture_default_str();
  render_cmd->add_option("--reversal-window-s", render.reversal_window_s,
                         "a lane change reversed within this many seconds counts as none")
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc != 0 && causal_cmd->parsed() ? 1 : rc;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);

  if (*run_cmd) {
    if (run.checkpoint.empty() && follow_endpoint.empty() && run.policy.empty()) {
      std::cerr << "avdrl-evaluator run: give --checkpoint, --policy or --follow\n";
      return 2;
    }
    // A learner address without a scheme, HOST:PORT[@...], means tcp://HOST:PORT[@...] (an existing
    // file of that name stays a file); anything else is checked where it is used.
    follow_endpoint = avdrl::service::WithTcpScheme(follow_endpoint);
    if (!run.checkpoint.empty() && !std::filesystem::exists(run.checkpoint)) {
      run.checkpoint = avdrl::service::WithTcpScheme(run.checkpoint, /*allow_at_suffix=*/true);
    }
    if (absl::Status st = ParseLaneChanges(run_lane_changes, &run.eval.explain_options); !st.ok()) {
      return Report(st);
    }
    if (!sim_config_path.empty()) {
      avdrl::proto::SimConfig sim;
      if (absl::Status st = avdrl::ReadTextProtoFile(sim_config_path, &sim); !st.ok()) return Report(st);
      run.eval.sim_override = sim;
    }
    run.eval.progress = !quiet;
    run.eval.replays = !no_replays;
    run.eval.write_trace = !no_trace;
    run.eval.explain = !no_explain;
    run.eval.stop = &g_stop;
    run.timeout = Ms(timeout_s);
    if (!curve_key.empty()) {
      absl::StatusOr<avdrl::service::CurveKeyPair> keys = avdrl::service::ReadKeyPairFile(curve_key);
      if (!keys.ok()) return Report(keys.status());
      absl::StatusOr<std::string> server = avdrl::service::ReadPublicKeyFile(curve_server_key);
      if (!server.ok()) return Report(server.status());
      run.socket_setup = avdrl::service::CurveClientSetup(*keys, *server);
    }
    if (!follow_endpoint.empty()) {
      follow.learner = follow_endpoint;
      follow.out_dir = run.out_dir;
      follow.timeout = run.timeout;
      follow.socket_setup = run.socket_setup;
      follow.poll = Ms(poll_s);
      follow.idle_timeout = Ms(idle_timeout_s);
      follow.stop_when_done = !keep_following;
      follow.eval = run.eval;
      follow.eval.write_trace = follow_traces && !no_trace;
      follow.eval.explain = follow_traces && !no_explain;
      follow.eval.missing_lane_changes_are_errors = false;  // each checkpoint drives differently
      follow.eval.replays = false;  // one set per checkpoint would pile up; render picks any
      return Report(ev::FollowCommand(follow, &std::cout));
    }
    return Report(ev::RunCommand(run, &std::cout));
  }
  if (*explain_cmd) {
    if (absl::Status st = ParseLaneChanges(explain_lane_changes, &explain.explain); !st.ok()) return Report(st);
    return Report(ev::ExplainCommand(explain, &std::cout));
  }
  if (*compare_cmd) return Report(ev::CompareCommand(compare, &std::cout));
  if (*study_cmd) return Report(ev::StudyCommand(study, &std::cout));
  if (*curves_cmd) {
    curves.watch = Ms(curves_watch_s);
    curves.stop = &g_stop;
    return Report(ev::CurvesCommand(curves, &std::cout));
  }
  if (*csv_cmd) return Report(ev::ExportTraceCsv(ev::ResolveTracePath(csv_trace), csv_out));
  if (*causal_cmd) return Report(ev::CausalCommand(causal, &std::cout));
  if (*render_cmd) {
    if (!render_sim_config.empty()) {
      avdrl::proto::SimConfig sim;
      if (absl::Status st = avdrl::ReadTextProtoFile(render_sim_config, &sim); !st.ok()) return Report(st);
      render.sim_override = sim;
    }
    if (render_ep->count() > 0) render.episode = render_episode;
    if (render_seed_opt->count() > 0) render.seed = render_seed;
    return Report(ev::RenderCommand(render, &std::cout));
  }
  if (*intervene_cmd) {
    if (!intervene_kinds.empty()) {
      io.kinds.clear();
      for (const std::string& k : intervene_kinds) {
        absl::StatusOr<avdrl::sim::InterventionKind> kind = avdrl::sim::ParseInterventionKind(k);
        if (!kind.ok()) return Report(kind.status());
        io.kinds.push_back(*kind);
      }
    }
    io.progress = !intervene_quiet;
    return Report(ev::InterveneCommand(intervene, &std::cout));
  }
  return 2;
}
