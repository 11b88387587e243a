# avdrl_evaluator: evaluation episodes, driving metrics, attention traces, lane changes, the
# paper's explainability analyses (Figures 6-8), its causal analyses of attention (Figures 9 and
# 10, on common/causal), gnuplot figures and HTML reports (docs/evaluator.md). avdrl-evaluator is
# its command-line tool.
avdrl_add_library(avdrl_evaluator
  SOURCES
    causal_subcommand.cc
    causality.cc
    causality_report.cc
    checkpoint_source.cc
    commands.cc
    compare.cc
    curves.cc
    episode_runner.cc
    explain.cc
    explain_report.cc
    gnuplot.cc
    html_report.cc
    intervene.cc
    lane_change.cc
    metrics.cc
    progress.cc
    replay.cc
    stats.cc
    study.cc
    trace_io.cc
  PUBLIC_DEPS
    avdrl_causal
    avdrl_nn
    avdrl_rl
    avdrl_proto
    avdrl_service
    avdrl_sim
    avdrl_util
    absl::span
    absl::status
    absl::statusor
    absl::strings
    absl::str_format
    Threads::Threads
  PRIVATE_DEPS
    PkgConfig::CAIRO
    spdlog::spdlog
)

avdrl_add_executable(avdrl-evaluator
  SOURCES evaluator_main.cc
  DEPS avdrl_evaluator CLI11::CLI11 spdlog::spdlog
)
