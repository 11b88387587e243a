# Tests of sweep/: the library's parts, and avdrl-sweep end to end on real avdrl-train and
# avdrl-evaluator processes (a tiny sweep with pruning, killed and resumed).
avdrl_add_test(sweep_test SOURCES sweep_test.cc DEPS avdrl_sweep LABELS sweep)
add_test(NAME sweep_cli_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_cli_test.sh $<TARGET_FILE_DIR:avdrl-sweep>)
set_tests_properties(sweep_cli_test PROPERTIES LABELS sweep TIMEOUT 600)
