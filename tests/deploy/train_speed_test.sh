#!/usr/bin/env bash
# deploy/bench/train_speed.sh runs end to end on a tiny budget and prints its table: four rows
# (avdrl-train and the service, at the preset's 2 update threads and at 1), each with a wall
# time, a positive env-steps/s figure and a projection; bad arguments are refused by name.
# No timing is asserted: the figures are the benchmark's to print.
#   train_speed_test.sh BIN_DIR
set -uo pipefail
BIN=$(cd "$1" && pwd)
SRC=$(cd "$(dirname "$0")/../.." && pwd)
B="$SRC/deploy/bench/train_speed.sh"
fail=0
check() { if ! eval "$2"; then echo "FAIL: $1" >&2; fail=1; fi; }

out=$("$B" --bin "$BIN" --steps 2048 2>&1)
rc=$?
echo "$out"
check "exit 0" "[ $rc -eq 0 ]"
check "header" "grep -q '^run .*env steps/s' <<<\"\$out\""
rows=$(grep -cE '^(avdrl-train|service), [12] update thread.* [0-9]+\.[0-9]+ +[1-9][0-9]* +[0-9]+\.[0-9]$' <<<"$out")
check "four rows with figures (got $rows)" "[ $rows -eq 4 ]"

bad=$("$B" --bin "$BIN" --steps 12 2>&1); rc=$?
check "small --steps refused" "[ $rc -eq 2 ] && grep -q 'steps must be an integer >= 2048' <<<\"\$bad\""
bad=$("$B" --bin "$BIN" --preset nope 2>&1); rc=$?
check "unknown preset refused" "[ $rc -eq 2 ] && grep -q \"no preset 'nope'\" <<<\"\$bad\""
bad=$("$B" --frobnicate 2>&1); rc=$?
check "unknown flag refused" "[ $rc -eq 2 ] && grep -q \"unknown argument '--frobnicate'\" <<<\"\$bad\""
check "--help" "grep -q 'deploy/bench/train_speed.sh' <<<\"\$(\"\$B\" --help)\""
exit $fail
