cmake_minimum_required(VERSION 3.25)
project(avdrl VERSION 0.1.0 LANGUAGES CXX)

# ---- Options -------------------------------------------------------------------------------------
option(AVDRL_BUILD_TESTS "Build the GoogleTest suites under tests/" ON)
option(AVDRL_BUILD_BENCHMARKS "Build the Google Benchmark binaries" ON)
option(AVDRL_NATIVE "Compile with -march=native (turn off for portable binaries)" ON)
option(AVDRL_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
set(AVDRL_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. 'address,undefined' (empty: none)")
option(AVDRL_FUZZ "Build the libFuzzer harnesses under fuzz/ (clang; instruments every library)" OFF)
if(AVDRL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "AVDRL_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(AVDRL_SANITIZE "fuzzer-no-link,address,undefined")
  set(AVDRL_BUILD_TESTS OFF)
  set(AVDRL_BUILD_BENCHMARKS OFF)
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(AVDRL_RELEASE_FLAGS "-O3 -DNDEBUG" CACHE STRING "Compiler flags of the Release build type")
set(CMAKE_CXX_FLAGS_RELEASE "${AVDRL_RELEASE_FLAGS}")

include(cmake/AvdrlHelpers.cmake)

# ---- Dependencies (all from Debian 12 packages; see scripts/setup.sh) ----------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)
find_package(absl REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(cppzmq REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
# cairo draws the evaluator's replay videos (libcairo2-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
# The ONNX protobuf schema and checker for avdrl-model's ONNX export (libonnx-dev).
find_package(ONNX REQUIRED)
if(AVDRL_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
endif()
if(AVDRL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# ---- Project layout --------------------------------------------------------------------------------
add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(actor)
add_subdirectory(learner)
add_subdirectory(evaluator)
add_subdirectory(sweep)
if(AVDRL_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(AVDRL_FUZZ)
  add_subdirectory(fuzz)
endif()

# `cmake --build build --target avdrl_binaries`: every command-line tool (scripts/setup.sh), no
# tests or benchmarks.
get_property(AVDRL_BINARIES GLOBAL PROPERTY AVDRL_BINARIES)
add_custom_target(avdrl_binaries DEPENDS ${AVDRL_BINARIES})
