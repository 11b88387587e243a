# Tests of evaluator/ (the avdrl_evaluator library and its commands). Fast: small models, short
# episodes, fake learner sockets on 127.0.0.1; no test needs gnuplot except gnuplot_test, which
# skips itself when gnuplot is not installed.
foreach(t stats lane_change metrics trace_io checkpoint_source episode_runner explain commands gnuplot)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.cc)
    avdrl_add_test(evaluator_${t}_test SOURCES ${t}_test.cc DEPS avdrl_evaluator LABELS evaluator)
  endif()
endforeach()
