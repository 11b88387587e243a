# libFuzzer harnesses for every decoder and parser a client or a file can reach (docs/robustness.md).
# Built only with -DAVDRL_FUZZ=ON and clang, which also builds every library with
# -fsanitize=fuzzer-no-link,address,undefined. scripts/fuzz.sh builds and runs them.
function(avdrl_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} spdlog::spdlog protobuf::libprotobuf)
  avdrl_target_defaults(${name})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  set_property(GLOBAL APPEND PROPERTY AVDRL_FUZZERS ${name})
endfunction()

avdrl_add_fuzzer(fuzz_chunk SOURCES fuzz_chunk.cc DEPS avdrl_learner avdrl_chunk_codec avdrl_service avdrl_rl)
avdrl_add_fuzzer(fuzz_envelope SOURCES fuzz_envelope.cc DEPS avdrl_learner avdrl_service)
avdrl_add_fuzzer(fuzz_config_text SOURCES fuzz_config_text.cc DEPS avdrl_learner avdrl_rl)
avdrl_add_fuzzer(fuzz_checkpoint SOURCES fuzz_checkpoint.cc DEPS avdrl_rl avdrl_nn)
avdrl_add_fuzzer(fuzz_scenario SOURCES fuzz_scenario.cc DEPS avdrl_sim avdrl_util)
avdrl_add_fuzzer(fuzz_csv SOURCES fuzz_csv.cc DEPS avdrl_sim avdrl_util)
# Writes each harness's seed corpus from real messages and files (scripts/fuzz.sh runs it first).
add_executable(fuzz_seed_corpus seed_corpus.cc)
target_link_libraries(fuzz_seed_corpus PRIVATE avdrl_rl avdrl_service avdrl_nn)
avdrl_target_defaults(fuzz_seed_corpus)
set_target_properties(fuzz_seed_corpus PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
get_property(AVDRL_FUZZERS GLOBAL PROPERTY AVDRL_FUZZERS)
add_custom_target(avdrl_fuzzers DEPENDS ${AVDRL_FUZZERS} fuzz_seed_corpus)
