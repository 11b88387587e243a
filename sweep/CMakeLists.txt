# sweep/: training sweeps (library avdrl_sweep and the avdrl-sweep binary, docs/tuning.md). It
# drives avdrl-train and avdrl-evaluator as processes and reads their outputs.
avdrl_add_library(avdrl_sweep
  SOURCES sweep.cc
  PUBLIC_DEPS
    avdrl_rl
    avdrl_evaluator
    avdrl_util
    avdrl_proto
    absl::status
    absl::statusor
    absl::strings
    absl::str_format
    Threads::Threads
)
avdrl_add_executable(avdrl-sweep
  SOURCES avdrl_sweep_main.cc
  DEPS avdrl_sweep CLI11::CLI11
)
