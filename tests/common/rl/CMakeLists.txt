avdrl_add_test(avdrl_rl_test
  SOURCES
    checkpoint_test.cc
    collector_test.cc
    parallel_collector_test.cc
    config_test.cc
    gae_test.cc
    imitation_test.cc
    parallel_test.cc
    obs_normalizer_test.cc
    ppo_test.cc
    trainer_test.cc
    training_core_test.cc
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

# --set / --seed on the real avdrl-train and avdrl-learner binaries.
add_test(NAME rl_overrides_cli_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/overrides_cli_test.sh $<TARGET_FILE:avdrl-train>
                 $<TARGET_FILE:avdrl-learner> ${PROJECT_SOURCE_DIR})
set_tests_properties(rl_overrides_cli_test PROPERTIES TIMEOUT 120)
