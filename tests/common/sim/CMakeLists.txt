foreach(t pymath params traffic spawn observation env vec_env replay intervention)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.cc)
    avdrl_add_test(sim_${t}_test SOURCES ${t}_test.cc DEPS avdrl_sim)
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim_bench.cc)
  avdrl_add_benchmark(sim_bench SOURCES sim_bench.cc DEPS avdrl_sim)
endif()

# The avdrl-sim command line (flags, config forms, errors).
if(TARGET avdrl-sim)
  add_test(NAME sim_cli_test
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.sh $<TARGET_FILE:avdrl-sim> ${PROJECT_SOURCE_DIR}
            $<TARGET_FILE:avdrl-evaluator>)
endif()
