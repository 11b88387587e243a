# Shared compile settings and helper functions for avdrl targets.

# avdrl_target_defaults(<target>): warnings, -march=native and sanitizers for one of our own targets.
function(avdrl_target_defaults target)
  # No FMA contraction: the simulator reproduces highway-env's float64 arithmetic operation by
  # operation (Eigen still uses explicit FMA instructions where it vectorises).
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -ffp-contract=off)
  if(AVDRL_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(AVDRL_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  if(AVDRL_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${AVDRL_SANITIZE} -fno-omit-frame-pointer
                                             -fno-sanitize-recover=all)
    target_link_options(${target} PRIVATE -fsanitize=${AVDRL_SANITIZE})
    # GCC 12's -Wmaybe-uninitialized reports false positives inside libstdc++ (<regex>,
    # std::function) once the sanitizers change inlining; the plain build keeps the warning.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
    endif()
  endif()
endfunction()

# avdrl_add_library(<name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
function(avdrl_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  avdrl_target_defaults(${name})
endfunction()

# avdrl_add_executable(<name> SOURCES ... [DEPS ...]): a binary installed as <name>.
function(avdrl_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  avdrl_target_defaults(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION bin)
  set_property(GLOBAL APPEND PROPERTY AVDRL_BINARIES ${name})
endfunction()

# avdrl_add_test(<name> SOURCES ... [DEPS ...] [LABELS ...]): a GoogleTest binary, tests discovered by CTest.
function(avdrl_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE AVDRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             AVDRL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  avdrl_target_defaults(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
endfunction()

# avdrl_add_benchmark(<name> SOURCES ... [DEPS ...]): a Google Benchmark binary under bench/.
function(avdrl_add_benchmark name)
  if(NOT AVDRL_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  avdrl_target_defaults(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()
