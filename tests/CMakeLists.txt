# Test suites mirror the source tree: tests/common/sim/foo_test.cc tests common/sim/foo.cc.
foreach(sub common/util common/sim common/nn common/rl common/causal common/service learner evaluator sweep service deploy)
  add_subdirectory(${sub})
endforeach()
