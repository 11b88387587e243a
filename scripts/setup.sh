#!/usr/bin/env bash
# Installs avdrl's build dependencies from Debian 12 packages and builds the binaries (the
# command-line tools the main job and users run; scripts/test.sh builds the tests).
# Non-interactive and idempotent; run as root (or with sudo available) on a fresh Debian 12 machine.
#   scripts/setup.sh            install + configure + build the binaries (Release, build/bin)
#   scripts/setup.sh --deps     install only
# Environment: BUILD_DIR (default build), CMAKE_ARGS (extra configure flags), JOBS (default nproc).
set -euo pipefail
cd "$(dirname "$0")/.."
setup_start=$(date +%s)

PACKAGES=(
  build-essential cmake pkg-config git ca-certificates
  libeigen3-dev libzmq3-dev cppzmq-dev libprotobuf-dev protobuf-compiler
  libspdlog-dev zlib1g-dev libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev libabsl-dev
  gnuplot-nox graphviz libcairo2-dev ffmpeg chromium
  libonnx-dev python3-onnx openssh-server openssh-client
  prometheus-cpp-dev libcivetweb-dev libcurl4-openssl-dev libyaml-cpp-dev
  slurmctld slurmd slurm-client munge iproute2
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages already installed"
fi

[ "${1:-}" = "--deps" ] && exit 0

BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
# shellcheck disable=SC2086
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-}
cmake --build "$BUILD_DIR" -j "$JOBS" --target avdrl_binaries
echo "setup: built the binaries into $BUILD_DIR/bin in $(( $(date +%s) - setup_start )) s"
