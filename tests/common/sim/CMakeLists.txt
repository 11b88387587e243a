foreach(t pymath params traffic spawn observation env vec_env replay intervention)
  avdrl_add_test(sim_${t}_test SOURCES ${t}_test.cc DEPS avdrl_sim)
endforeach()
avdrl_add_benchmark(sim_bench SOURCES sim_bench.cc DEPS avdrl_sim)

# The avdrl-sim command line (flags, config forms, errors).
add_test(NAME sim_cli_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.sh $<TARGET_FILE:avdrl-sim> ${PROJECT_SOURCE_DIR}
          $<TARGET_FILE:avdrl-evaluator>)
