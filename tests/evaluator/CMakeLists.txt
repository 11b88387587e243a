# Tests of evaluator/ (the avdrl_evaluator library and its commands). Fast: small models, short
# episodes, fake learner sockets on 127.0.0.1; no test needs gnuplot except gnuplot_test, which
# skips itself when gnuplot is not installed. The causal command's file forms need Graphviz (`dot`,
# as common/causal's tests); the trace form's tests check the .dot fallback without it.
foreach(t stats study lane_change metrics trace_io checkpoint_source episode_runner explain commands gnuplot curves
          causality causal_subcommand intervene replay)
  avdrl_add_test(evaluator_${t}_test SOURCES ${t}_test.cc DEPS avdrl_evaluator LABELS evaluator)
endforeach()

# The command-line test: a fixture writes checkpoints, then the real binary runs every subcommand.
add_executable(evaluator_fixture fixture_main.cc)
target_link_libraries(evaluator_fixture PRIVATE avdrl_evaluator CLI11::CLI11 GTest::gtest)
avdrl_target_defaults(evaluator_fixture)
set_target_properties(evaluator_fixture PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
add_test(NAME evaluator_cli_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:avdrl-evaluator>
                 $<TARGET_FILE:evaluator_fixture>)
set_tests_properties(evaluator_cli_test PROPERTIES LABELS evaluator TIMEOUT 300)

# The replay page in headless Chromium (skipped without it) and the MP4 (when ffmpeg runs).
add_test(NAME evaluator_replay_browser_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_browser_test.sh $<TARGET_FILE:avdrl-evaluator>
                 $<TARGET_FILE:evaluator_fixture>)
set_tests_properties(evaluator_replay_browser_test PROPERTIES LABELS "evaluator;browser" TIMEOUT 300
                     SKIP_RETURN_CODE 77)

# Against the real learner (a few seconds; -DAVDRL_EVALUATOR_LIVE_LEARNER_TEST=OFF leaves it out).
option(AVDRL_EVALUATOR_LIVE_LEARNER_TEST "Run the evaluator against a live avdrl-learner" ON)
if(AVDRL_EVALUATOR_LIVE_LEARNER_TEST AND TARGET avdrl-learner)
  add_test(NAME evaluator_live_learner_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/live_learner_test.sh $<TARGET_FILE:avdrl-learner>
                   $<TARGET_FILE:avdrl-evaluator> $<TARGET_FILE:evaluator_fixture>)
  set_tests_properties(evaluator_live_learner_test PROPERTIES LABELS evaluator TIMEOUT 300)
endif()
