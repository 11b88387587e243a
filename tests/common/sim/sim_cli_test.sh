#!/usr/bin/env bash
# avdrl-sim's command line: --help of every subcommand; rollout reads a SimConfig or a RunConfig
# (its sim section: the same episodes); a file that is neither is an error naming the field;
# rollout --checkpoint drives a trained policy: its first episode (seed S) is avdrl-evaluator run's
# episode 0 with --seed S, to the printed digits.
# Usage: sim_cli_test.sh AVDRL_SIM SOURCE_DIR AVDRL_EVALUATOR
set -euo pipefail
SIM=$1 SRC=$2 EVAL=$3
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
for cmd in replay rollout bench; do
  grep -q -- "--" <<<"$("$SIM" "$cmd" --help)" || fail "$cmd --help"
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
grep -q "no_such_field" <<<"$msg" || fail "bad config: $msg"
ckpt="$SRC/docs/reproduction/checkpoints/baseline-s0.pb"
"$SIM" rollout --checkpoint "$ckpt" --seed 1000 --episodes 2 > "$T/ckpt.txt" 2> "$T/ckpt.err" \
  || fail "rollout --checkpoint: $(cat "$T/ckpt.err")"
grep -q "driving .*baseline-s0.pb" "$T/ckpt.err" || fail "rollout --checkpoint names no policy: $(cat "$T/ckpt.err")"
"$EVAL" run --checkpoint "$ckpt" --episodes 1 --seed 1000 --out "$T/eval" --no-trace --no-explain --quiet \
  > /dev/null 2>&1 || fail "evaluator run"
want=$(awk -F, 'NR == 2 { printf "%.3f %d %.1f", $10, $3, $7 }' "$T/eval/episodes.csv")
got=$(awk '$1 == "0" { printf "%.3f %d %.1f", $2, $3, $6 }' "$T/ckpt.txt")
[ -n "$want" ] && [ "$got" = "$want" ] || fail "rollout --checkpoint episode 0: '$got', evaluator: '$want'"
set +e
msg=$("$SIM" rollout --checkpoint "$ckpt" --policy idm --episodes 1 2>&1)
rc=$?
printf 'not a checkpoint' > "$T/bad.pb"
msg2=$("$SIM" rollout --checkpoint "$T/bad.pb" --episodes 1 2>&1)
rc2=$?
set -e
[ "$rc" -ne 0 ] && grep -q "excludes" <<<"$msg" || fail "--checkpoint with --policy: exit $rc: $msg"
[ "$rc2" -eq 1 ] && grep -q "bad.pb" <<<"$msg2" || fail "bad checkpoint: exit $rc2: $msg2"
echo "sim_cli_test: ok"
