#!/usr/bin/env bash
# Builds the libFuzzer harnesses (fuzz/, clang, every library under ASan + UBSan + coverage) and
# runs each one for a bounded time from a seed corpus of real messages and files; a crash, a leak,
# undefined behaviour or a timeout fails the script and leaves the input in BUILD_DIR/artifacts/.
# Inputs under fuzz/regressions/<harness>/ (past findings) are replayed first.
#   scripts/fuzz.sh                  every harness for FUZZ_SECONDS (default 30) each
#   FUZZ_RUNS=2000000 scripts/fuzz.sh   every harness for that many executions instead
# Environment: BUILD_DIR (default build-fuzz), FUZZ_SECONDS, FUZZ_RUNS, JOBS.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
scripts/setup.sh --deps
need=()
for p in clang libclang-rt-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if ((${#need[@]})); then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
BUILD_DIR=${BUILD_DIR:-build-fuzz}
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$BUILD_DIR" -DAVDRL_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ -DAVDRL_RELEASE_FLAGS=-O1 \
  "${launcher[@]}" > "$BUILD_DIR.configure.log" 2>&1 || { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" --target avdrl_fuzzers -j "${JOBS:-$(nproc)}"
echo "fuzz.sh: built the harnesses in $(( $(date +%s) - start )) s"

corpus="$BUILD_DIR/corpus"
rm -rf "$corpus" "$BUILD_DIR/artifacts"
mkdir -p "$BUILD_DIR/artifacts"
"$BUILD_DIR/fuzz/fuzz_seed_corpus" "$corpus"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
limit=(-max_total_time="${FUZZ_SECONDS:-30}")
[ -n "${FUZZ_RUNS:-}" ] && limit=(-runs="$FUZZ_RUNS")
failed=0 total=0
printf '%-18s %12s %8s %s\n' harness executions seconds result
for h in fuzz_chunk fuzz_envelope fuzz_config_text fuzz_checkpoint fuzz_scenario fuzz_csv; do
  bin="$BUILD_DIR/fuzz/$h" log="$BUILD_DIR/$h.log"
  if [ -d "fuzz/regressions/$h" ] && compgen -G "fuzz/regressions/$h/*" > /dev/null; then
    if ! "$bin" -runs=1 fuzz/regressions/$h/* > "$BUILD_DIR/$h.regressions.log" 2>&1; then
      echo "fuzz.sh: $h fails on a past finding (fuzz/regressions/$h); see $BUILD_DIR/$h.regressions.log"
      failed=1
    fi
  fi
  t0=$(date +%s)
  rc=0
  "$bin" "${limit[@]}" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
    -artifact_prefix="$BUILD_DIR/artifacts/$h-" "$corpus/$h" > "$log" 2>&1 || rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  runs=${runs:-0}
  total=$((total + runs))
  result=ok
  if [ "$rc" -ne 0 ]; then
    result="FAILED (rc $rc; $log, input in $BUILD_DIR/artifacts/)"
    failed=1
  fi
  printf '%-18s %12s %8s %s\n' "$h" "$runs" "$(( $(date +%s) - t0 ))" "$result"
done
echo "fuzz.sh: $total executions in all; $(( $(date +%s) - start )) s"
if [ "$failed" -ne 0 ]; then
  echo "fuzz.sh: FAILED. Add the input to fuzz/regressions/<harness>/ with the fix." >&2
  tail -30 "$BUILD_DIR"/fuzz_*.log | grep -E "ERROR|SUMMARY|==" | head -20 >&2 || true
  exit 1
fi
