#!/usr/bin/env bash
# avdrl-sim's command line: --help of every subcommand; rollout reads a SimConfig or a RunConfig
# (its sim section: the same episodes); a file that is neither is an error naming the field.
# Usage: sim_cli_test.sh AVDRL_SIM SOURCE_DIR
set -euo pipefail
SIM=$1 SRC=$2
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
for cmd in replay rollout bench; do
  "$SIM" "$cmd" --help | grep -q -- "--" || fail "$cmd --help"
done
"$SIM" rollout --config "$SRC/deploy/configs/paper_sim.pbtxt" --seed 3 --episodes 2 --policy idm \
  | grep '^episodes:' > "$T/sim.txt"
"$SIM" rollout --config "$SRC/deploy/configs/paper.pbtxt" --seed 3 --episodes 2 --policy idm \
  | grep '^episodes:' > "$T/run.txt"
[ -s "$T/sim.txt" ] || fail "rollout printed no summary"
cmp -s "$T/sim.txt" "$T/run.txt" || fail "RunConfig and its SimConfig differ: $(cat "$T/sim.txt" "$T/run.txt")"
echo 'lanes_count: 3 no_such_field: 1' > "$T/bad.pbtxt"
set +e
msg=$("$SIM" rollout --config "$T/bad.pbtxt" --seed 1 --episodes 1 --policy idm 2>&1)
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "bad config: exit $rc"
echo "$msg" | grep -q "no_such_field" || fail "bad config: $msg"
echo "sim_cli_test: ok"
