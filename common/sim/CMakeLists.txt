avdrl_add_library(avdrl_sim
  SOURCES
    env.cc
    intervention.cc
    observation.cc
    params.cc
    pymath.cc
    replay.cc
    scenario.cc
    scripted_policy.cc
    spawn.cc
    traffic.cc
    vec_env.cc
  PUBLIC_DEPS
    avdrl_proto
    avdrl_util
    absl::status
    absl::statusor
)

avdrl_add_executable(avdrl-sim
  SOURCES avdrl_sim_main.cc
  DEPS avdrl_sim avdrl_rl avdrl_nn avdrl_util CLI11::CLI11 Threads::Threads
)
