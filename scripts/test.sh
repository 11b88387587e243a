#!/usr/bin/env bash
# Sets up (scripts/setup.sh: packages and binaries), builds the tests and benchmarks, then runs the
# whole test suite with CTest. Idempotent.
# Environment: BUILD_DIR (default build), CMAKE_ARGS, JOBS, CTEST_ARGS.
set -euo pipefail
cd "$(dirname "$0")/.."
test_start=$(date +%s)
scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}"
echo "test.sh: built the tests; setup and build took $(( $(date +%s) - test_start )) s"
# shellcheck disable=SC2086
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "${JOBS:-$(nproc)}" ${CTEST_ARGS:-}
