avdrl_add_test(avdrl_rl_test
  SOURCES
    collector_test.cc
    config_test.cc
    gae_test.cc
    imitation_test.cc
    parallel_test.cc
    ppo_test.cc
  DEPS avdrl_rl
)
