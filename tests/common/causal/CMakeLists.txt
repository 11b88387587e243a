# Tests for common/causal (ICD, TS-ICD, CI tests, PAG formats, the causal command).
add_library(avdrl_causal_test_util STATIC test_util.cc)
target_link_libraries(avdrl_causal_test_util PUBLIC avdrl_causal avdrl_util)
target_compile_definitions(avdrl_causal_test_util PRIVATE AVDRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
avdrl_target_defaults(avdrl_causal_test_util)

avdrl_add_test(causal_reference_cases_test SOURCES reference_cases_test.cc
               DEPS avdrl_causal avdrl_causal_test_util)
avdrl_add_test(causal_py_set_test SOURCES py_set_test.cc
               DEPS avdrl_causal avdrl_causal_test_util avdrl_util)
avdrl_add_test(causal_pag_test SOURCES pag_test.cc DEPS avdrl_causal)
avdrl_add_test(causal_orientation_test SOURCES orientation_test.cc
               DEPS avdrl_causal avdrl_causal_test_util avdrl_util)
avdrl_add_test(causal_icd_test SOURCES icd_test.cc DEPS avdrl_causal avdrl_causal_test_util)
avdrl_add_test(causal_ci_test_test SOURCES ci_test_test.cc DEPS avdrl_causal)
avdrl_add_test(causal_correlation_test SOURCES correlation_test.cc DEPS avdrl_causal)
avdrl_add_test(causal_ts_icd_test SOURCES ts_icd_test.cc DEPS avdrl_causal)
avdrl_add_test(causal_command_test SOURCES causal_command_test.cc
               DEPS avdrl_causal avdrl_causal_test_util avdrl_util)
avdrl_add_benchmark(causal_benchmark SOURCES causal_benchmark.cc DEPS avdrl_causal)
