#!/usr/bin/env bash
# Pulls checkpoints from a live avdrl-learner on 127.0.0.1: the learner starts with a small run
# config and no actors, SIGUSR1 makes it write checkpoint version 0, then avdrl-evaluator pulls it
# by `@latest`, by version, and with --follow (which stops once the learner has nothing new).
#   live_learner_test.sh AVDRL_LEARNER AVDRL_EVALUATOR EVALUATOR_FIXTURE
set -euo pipefail
LEARNER=$1
EVAL=$2
FIX=$3
T=$(mktemp -d)
LPID=""
cleanup() {
  if [ -n "$LPID" ] && kill -0 "$LPID" 2> /dev/null; then
    kill -TERM "$LPID" 2> /dev/null || true
    for _ in $(seq 50); do kill -0 "$LPID" 2> /dev/null || break; sleep 0.1; done
    kill -KILL "$LPID" 2> /dev/null || true
  fi
  rm -rf "$T"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; [ -f "$T/learner.log" ] && tail -20 "$T/learner.log" >&2; exit 1; }
export AVDRL_GNUPLOT=avdrl-no-such-gnuplot

mapfile -t PORTS < <("$FIX" --free-ports)
CONTROL="tcp://127.0.0.1:${PORTS[0]}"
cat > "$T/run.pbtxt" <<CFG
sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5
      duration_s: 4 offroad_terminal: true }
model { architecture: ARCH_EGO_ATTENTION attention_heads: 2 feature_size: 16
        embedding_hidden_size: 16 head_hidden_layers: 1 head_hidden_size: 16 }
train { seed: 1 num_envs: 2 steps_per_env: 64 total_env_steps: 100000 }
CFG
"$LEARNER" --config "$T/run.pbtxt" --run-dir "$T/run" --control-bind "$CONTROL" \
  --trajectory-bind "tcp://127.0.0.1:${PORTS[1]}" --weights-bind "tcp://127.0.0.1:${PORTS[2]}" \
  > "$T/learner.log" 2>&1 &
LPID=$!

# Wait until it listens, ask it for a checkpoint (SIGUSR1), and pull until it is there.
for _ in $(seq 300); do
  grep -q "listening" "$T/learner.log" && break
  kill -0 "$LPID" 2> /dev/null || fail "the learner exited"
  sleep 0.1
done
grep -q "listening" "$T/learner.log" || fail "the learner did not start"
kill -USR1 "$LPID"
ok=0
for _ in $(seq 50); do
  if "$EVAL" run --checkpoint "$CONTROL@latest" --timeout-s 2 --episodes 2 --quiet --no-trace \
       --out "$T/latest" > "$T/latest.txt" 2> "$T/latest.err"; then
    ok=1
    break
  fi
  sleep 0.2
done
[ "$ok" -eq 1 ] || fail "no checkpoint from the live learner: $(cat "$T/latest.err")"
grep -q "policy_version: 0" "$T/latest/run_info.pbtxt" || fail "run_info: $(cat "$T/latest/run_info.pbtxt")"
grep -q "attention-2h@v0: 2 episodes" "$T/latest.txt" || fail "summary: $(cat "$T/latest.txt")"

status=$("$LEARNER" status --connect "$CONTROL" --timeout-s 5) || fail "status: $status"
grep -qx "checkpoints kept: 0" <<<"$status" || fail "status does not list the kept checkpoint: $status"

"$EVAL" run --checkpoint "$CONTROL@0" --timeout-s 5 --episodes 2 --quiet --out "$T/v0" > /dev/null 2>&1 \
  || fail "pull of version 0"
cmp -s "$T/latest/episodes.csv" "$T/v0/episodes.csv" || fail "@latest and @0 differ"

set +e
"$EVAL" run --checkpoint "$CONTROL@99" --timeout-s 5 --out "$T/x" --quiet > /dev/null 2> "$T/err.txt"
rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "NOT_FOUND" "$T/err.txt" || fail "version 99: rc $rc, $(cat "$T/err.txt")"

"$EVAL" run --follow "$CONTROL" --timeout-s 5 --poll-s 0.2 --idle-timeout-s 1 --episodes 2 --quiet \
  --out "$T/follow" > /dev/null 2>&1 || fail "--follow"
[ "$(wc -l < "$T/follow/curve.csv")" -eq 2 ] || fail "curve.csv: $(cat "$T/follow/curve.csv")"

# A learner address without a scheme: HOST:PORT means tcp://HOST:PORT for --checkpoint, --follow
# and avdrl-learner status --connect.
PLAIN="127.0.0.1:${PORTS[0]}"
"$EVAL" run --checkpoint "$PLAIN@0" --timeout-s 5 --episodes 2 --quiet --out "$T/plain_v0" \
  > /dev/null 2> "$T/plain.err" || fail "--checkpoint $PLAIN@0: $(cat "$T/plain.err")"
cmp -s "$T/v0/episodes.csv" "$T/plain_v0/episodes.csv" || fail "$PLAIN@0 and $CONTROL@0 differ"
"$EVAL" run --follow "$PLAIN" --timeout-s 5 --poll-s 0.2 --idle-timeout-s 1 --episodes 2 --quiet \
  --out "$T/plain_follow" > /dev/null 2> "$T/plain_follow.err" \
  || fail "--follow $PLAIN: $(cat "$T/plain_follow.err")"
[ "$(wc -l < "$T/plain_follow/curve.csv")" -eq 2 ] || fail "curve.csv: $(cat "$T/plain_follow/curve.csv")"
status=$("$LEARNER" status --connect "$PLAIN" --timeout-s 5) || fail "status --connect $PLAIN: $status"
grep -qx "version: 0" <<<"$status" || fail "status --connect $PLAIN: $status"
# Addresses that are not tcp endpoints: exit code 1 with a message naming them, never an abort.
expect_refused() {  # WHAT ARGS...
  local what=$1 rc=0
  shift
  "$@" > /dev/null 2> "$T/refused.err" || rc=$?
  [ "$rc" -eq 1 ] || fail "$what: exit code $rc, expected 1: $(cat "$T/refused.err")"
  grep -qF -- "$what" "$T/refused.err" || fail "the error does not name '$what': $(cat "$T/refused.err")"
}
for bad in "127.0.0.1" "ipc:///tmp/avdrl-no-learner" "tcp://bad host:5557" "tcp://127.0.0.1:0"; do
  expect_refused "$bad" "$EVAL" run --follow "$bad" --timeout-s 1 --quiet --out "$T/refused"
  expect_refused "$bad" "$EVAL" run --checkpoint "$bad" --timeout-s 1 --quiet --out "$T/refused"
  expect_refused "$bad" "$LEARNER" status --connect "$bad" --timeout-s 1
done
expect_refused "tcp://bad host:5557" \
  "$EVAL" run --checkpoint "tcp://bad host:5557@latest" --timeout-s 1 --quiet --out "$T/refused"
echo "evaluator_live_learner_test: all checks passed"
