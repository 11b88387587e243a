# evaluator/: the evaluator library and binaries (avdrl-model, avdrl-evaluator).
# Each tool keeps its own CMake fragment so that it can be built on its own.
foreach(part model_tool evaluator)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${part}.cmake)
endforeach()
