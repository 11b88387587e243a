# Test suites mirror the source tree: tests/common/sim/foo_test.cc tests common/sim/foo.cc.
foreach(sub common/util common/sim common/nn common/rl common/causal common/service actor learner evaluator sweep service deploy bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
