avdrl_add_test(avdrl_rl_test
  SOURCES
    checkpoint_test.cc
    collector_test.cc
    config_test.cc
    gae_test.cc
    imitation_test.cc
    parallel_test.cc
    ppo_test.cc
    trainer_test.cc
  DEPS avdrl_rl
)

avdrl_add_test(avdrl_rl_learning_test
  SOURCES learning_test.cc
  DEPS avdrl_rl
  LABELS slow
)

avdrl_add_benchmark(avdrl_rl_bench
  SOURCES ppo_bench.cc
  DEPS avdrl_rl
)
