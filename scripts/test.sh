#!/usr/bin/env bash
# Sets up (scripts/setup.sh: packages and binaries), builds the tests and benchmarks, then runs the
# whole test suite with CTest. Idempotent.
# Environment: BUILD_DIR (default build), CMAKE_ARGS, JOBS, CTEST_ARGS.
set -euo pipefail
cd "$(dirname "$0")/.."
test_start=$(date +%s)
scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
# ONNX Runtime for the ONNX export's test (nn_onnx_runtime_test): the onnxruntime-node package from
# the npm registry, whose tarball carries its CPU binary (its install script, which fetches GPU
# builds from elsewhere, is not run). Without node/npm the test skips itself.
ORT_NODE_VERSION=1.31.1
if command -v npm > /dev/null && [ ! -d "$BUILD_DIR/npm/node_modules/onnxruntime-node" ]; then
  mkdir -p "$BUILD_DIR/npm"
  npm install --prefix "$BUILD_DIR/npm" --ignore-scripts --no-audit --no-fund --loglevel=error \
    "onnxruntime-node@$ORT_NODE_VERSION" > /dev/null \
    || echo "test.sh: could not install onnxruntime-node; nn_onnx_runtime_test will skip" >&2
fi
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}"
echo "test.sh: built the tests; setup and build took $(( $(date +%s) - test_start )) s"
# shellcheck disable=SC2086
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "${JOBS:-$(nproc)}" ${CTEST_ARGS:-}
