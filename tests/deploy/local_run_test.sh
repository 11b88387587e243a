#!/usr/bin/env bash
# deploy/local/run.sh with real processes on 127.0.0.1: short runs of the paper preset (a
# checkpoint every 2 updates) with 2 evaluation episodes.
#   - --help lists every flag the parser of deploy/local/run.sh (and deploy/hosts/run.sh) accepts;
#   - a run ends with every kept checkpoint, the final one included, in eval/curve/curve.csv, the
#     final evaluation in eval/v<final>/, an index.html whose links all resolve, named last;
#   - while it trains, a second run on its ports is refused before it starts (naming the first
#     run's dir and --port-base), and, with that check left out, refused after its learner start
#     (the learner answering is another run's), starting no actor;
#   - Ctrl-C stops every process and prints the exact command that resumes the run; --resume
#     without --run-dir resumes the newest run folder; logs are appended after a separator;
#     resuming a complete run keeps eval/v<final>/ as it is;
#   - failed starts say so (no "final checkpoint" message): a bad --set, --resume with nothing to
#     resume, a run dir that holds a run already.
#   local_run_test.sh BIN_DIR      (avdrl-learner, avdrl-actor, avdrl-evaluator)
# AVDRL_TEST_KEEP=1 keeps the temporary folder (its path is printed) to look at after a failure.
set -uo pipefail
BIN=$(cd "$1" && pwd)
SRC=$(cd "$(dirname "$0")/../.." && pwd)
RUN="$SRC/deploy/local/run.sh"
HOSTS_RUN="$SRC/deploy/hosts/run.sh"
T=$(mktemp -d)
RUNS="$T/runs"
GROUPS_STARTED=()
cleanup() {
  local g
  for g in "${GROUPS_STARTED[@]}"; do kill -TERM -- "-$g" 2>/dev/null; done
  sleep 1
  for g in "${GROUPS_STARTED[@]}"; do kill -KILL -- "-$g" 2>/dev/null; done
  [ -n "${AVDRL_TEST_KEEP:-}" ] && echo "kept $T" >&2 || rm -rf "$T"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  for f in "$T"/*.out; do [ -f "$f" ] && { echo "--- $f" >&2; tail -n 15 "$f" >&2; }; done
  exit 1
}
for b in avdrl-learner avdrl-actor avdrl-evaluator; do [ -x "$BIN/$b" ] || fail "no $BIN/$b"; done
export AVDRL_GNUPLOT=avdrl-no-such-gnuplot  # figures stay scripts (gnuplot_test covers them)

# shellcheck source=ports.sh
. "$(dirname "$0")/ports.sh"
free_base() {  # three free consecutive ports (a random base: tests may run in parallel)
  free_port_block 3 || fail "no free ports"
}
# start NAME ARGS...: the launcher in the background, in its own process group (so that SIGINT
# reaches it, as Ctrl-C would); output in $T/NAME.out. Sets $pid.
start() {
  local name=$1
  shift
  set -m
  "$RUN" --bin "$BIN" --runs-root "$RUNS" "$@" >"$T/$name.out" 2>&1 &
  pid=$!
  set +m
  GROUPS_STARTED+=("$pid")
}
# finish NAME SECONDS: waits (bounded) for the launcher started last; sets $rc. Fails when it is
# still running, or when any process it started is left.
finish() {
  local name=$1 limit=$2
  for _ in $(seq 1 $((limit * 5))); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.2
  done
  kill -0 "$pid" 2>/dev/null && fail "$name: still running after $limit s"
  wait "$pid"
  rc=$?
  for _ in $(seq 1 50); do kill -0 -- "-$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 -- "-$pid" 2>/dev/null && fail "$name: processes left behind: $(pgrep -g "$pid" -a)"
}
# launch NAME SECONDS ARGS...: start, then finish.
launch() {
  local name=$1 limit=$2
  shift 2
  start "$name" "$@"
  finish "$name" "$limit"
}
has() { grep -qF -- "$2" "$T/$1.out" || fail "$1: no '$2' in its output"; }
hasnt() { ! grep -qF -- "$2" <<<"$(grep '^run\.sh: ' "$T/$1.out")" || fail "$1: run.sh printed '$2'"; }
last_line() { tail -n 1 "$T/$1.out"; }
versions() { tail -n +2 "$1/eval/curve/curve.csv" | cut -d, -f1 | tr '\n' ' '; }
kept() { ls "$1/checkpoints" | sed -n 's/^ckpt-0*\([0-9][0-9]*\)\.pb$/\1/p' | sort -n; }
run_dir_of() { sed -n 's/^run\.sh: new run in \(.*\)$/\1/p' "$T/$1.out" | head -n 1; }
SHORT=(--set train.checkpoint_every_updates=2 --eval-episodes 2 --actors 2)

# --- --help: a usage text with every flag the parsers accept ---------------------------------------
for script in "$RUN" "$HOSTS_RUN"; do
  help=$("$script" --help) || fail "$script --help"
  grep -q '^Usage: ' <<<"$help" || fail "$script --help has no usage line"
  grep -qE '^(set |here=|usage\(\))' <<<"$help" && fail "$script --help prints script lines"
  for flag in $(sed -n 's/^    \(--[a-z-]*\)).*/\1/p' "$script"); do
    grep -qE -- "^  $flag( |$)" <<<"$help" || fail "$script --help does not list $flag"
  done
done
for flag in --eval-episodes --learner-arg --set --seed --resume --run-dir --port-base --no-eval; do
  grep -qE -- "^  $flag " <<<"$("$RUN" --help)" || fail "run.sh --help does not list $flag"
done

# --- Failed starts -----------------------------------------------------------------------------------
launch noresume 30 --resume
((rc != 0)) || fail "--resume with no run succeeded"
has noresume "no run to resume under $RUNS"
has noresume "pass --run-dir DIR"
[ ! -e "$RUNS" ] || fail "--resume with no run made a folder: $(ls -R "$RUNS")"
mkdir -p "$T/empty"
launch emptyresume 30 --resume --run-dir "$T/empty"
((rc != 0)) || fail "--resume of an empty folder succeeded"
has emptyresume "$T/empty has no checkpoint"
PB=$(free_base)
launch badset 60 --set ppo.clip_range=20 --port-base "$PB"
((rc != 0)) || fail "a bad --set succeeded"
has badset "ppo.clip_range must be in (0, 10]"
has badset "the learner failed to start"
hasnt badset "final checkpoint"
hasnt badset "stopping"
rm -rf "$RUNS"

# --- A run to the end, with a second run on its ports meanwhile ---------------------------------------
PA=$(free_base)
start a --total-env-steps 30000 "${SHORT[@]}" --port-base "$PA"
a_pid=$pid
for _ in $(seq 1 300); do
  "$BIN/avdrl-learner" status --connect "tcp://127.0.0.1:$((PA + 2))" --timeout-s 0.5 >/dev/null 2>&1 && break
  kill -0 "$a_pid" 2>/dev/null || fail "run a ended before its learner answered"
  sleep 0.2
done
A=$(run_dir_of a)
[ -n "$A" ] || fail "run a did not name its run dir"
# Refused before anything starts: no run folder, a message naming the other run and --port-base.
launch second 30 --total-env-steps 30000 "${SHORT[@]}" --port-base "$PA" --runs-root "$T/second-runs"
((rc == 1)) || fail "a second run on the same ports: exit code $rc"
has second "a learner already answers on tcp://127.0.0.1:$((PA + 2)) (run dir $A)"
has second "--port-base"
[ ! -e "$T/second-runs" ] || fail "the refused second run made a folder"
# With that check left out, the check after the start refuses it: no actor started.
AVDRL_RUN_SH_SKIP_PORT_CHECK=1 launch third 60 --total-env-steps 30000 "${SHORT[@]}" --port-base "$PA" \
  --runs-root "$T/third-runs"
((rc != 0)) || fail "a third run on the same ports succeeded"
has third "--port-base"
grep -qE "is another run's \(run dir $A\)|a port is in use" "$T/third.out" || fail "third: no reason given"
ls "$T"/third-runs/*/logs/actor-*.log >/dev/null 2>&1 && fail "the refused third run started actors"
hasnt third "training done"
kill -0 "$a_pid" 2>/dev/null || fail "run a ended early"
pid=$a_pid
finish a 300
((rc == 0)) || fail "run a: exit code $rc"
has a "training done"
hasnt a "stopping"
hasnt a "final checkpoint"
[ "$(last_line a)" = "run.sh: done; report: $A/index.html" ] || fail "run a's last line: $(last_line a)"
final=$(kept "$A" | tail -n 1)
[ -n "$final" ] || fail "run a kept no checkpoint"
curve=$(versions "$A")
for v in $(kept "$A"); do
  [[ " $curve" == *" $v "* ]] || fail "kept checkpoint version $v is not in the curve ($curve)"
done
[ "$(echo "$curve" | tr ' ' '\n' | grep . | sort -n -u | tr '\n' ' ')" = "$curve" ] ||
  fail "the curve is not in version order, once each: $curve"
[ -s "$A/eval/v$final/summary.json" ] && [ -s "$A/eval/v$final/index.html" ] || fail "no eval/v$final/"
[ ! -e "$A/eval/final" ] || fail "eval/final written"
[ -s "$A/index.html" ] || fail "no index.html"
for href in eval/v$final/index.html eval/curve/index.html eval/curve/curve.csv metrics.csv learner.log \
            logs/actor-1.log logs/evaluator.log logs/run.log; do
  grep -qF "href=\"$href\"" "$A/index.html" || fail "index.html does not link $href"
done
for href in $(sed -n 's/.*href="\([^"]*\)".*/\1/p' "$A/index.html"); do
  [ -e "$A/$href" ] || fail "index.html links $href, which is not there"
done
grep -q "^======== .*--run-dir $A ========$" "$A/logs/actor-1.log" || fail "actor log has no header line"
# A run dir that holds a run is not started over.
launch again 30 --run-dir "$A" --port-base "$(free_base)"
((rc != 0)) || fail "a second start in $A succeeded"
has again "already holds a run; continue it with --resume --run-dir $A"

# --- Ctrl-C, and the command it prints ---------------------------------------------------------------
PC=$(free_base)
start c --total-env-steps 40000 "${SHORT[@]}" --port-base "$PC"
for _ in $(seq 1 600); do
  C=$(run_dir_of c)
  [ -n "$C" ] && ls "$C"/checkpoints/ckpt-* >/dev/null 2>&1 && break
  kill -0 "$pid" 2>/dev/null || fail "run c ended before its first checkpoint"
  sleep 0.1
done
kill -INT "$pid"
finish c 90
((rc == 130)) || fail "Ctrl-C: exit code $rc"
has c "interrupted: stopping (the learner writes a final checkpoint)"
hasnt c "training done"
resume_line=$(sed -n 's/^run\.sh: stopped at checkpoint version [0-9]* (.*); to resume: //p' "$T/c.out")
want="$(printf '%q' "$RUN") --bin $(printf '%q' "$BIN") --total-env-steps 40000"
want="$want $(printf '%q ' "${SHORT[@]}")--port-base $PC --resume --run-dir $(printf '%q' "$C")"
[ "$resume_line" = "$want" ] || fail "Ctrl-C: resume command '$resume_line', want '$want'"
[ "$(last_line c)" = "run.sh: stopped; report: $C/index.html" ] || fail "run c's last line: $(last_line c)"
stopped_at=$(kept "$C" | tail -n 1)
[ ! -e "$C/eval/v$stopped_at" ] || fail "an interrupted run was evaluated"
# --resume without --run-dir: the newest run folder (c, after a).
launch resume 300 --total-env-steps 40000 "${SHORT[@]}" --port-base "$PC" --resume
((rc == 0)) || fail "resume: exit code $rc"
has resume "the newest run folder with a checkpoint is $C"
has resume "resuming $C"
final=$(kept "$C" | tail -n 1)
((final > stopped_at)) || fail "the resumed run did not train on ($stopped_at -> $final)"
[[ " $(versions "$C")" == *" $final "* ]] || fail "final version $final not in the resumed run's curve"
[ -s "$C/eval/v$final/summary.json" ] || fail "no eval/v$final/ after the resumed run"
for log in logs/actor-1.log logs/evaluator.log logs/run.log; do
  [ "$(grep -c '^======== ' "$C/$log")" -eq 2 ] || fail "$log: not two runs' sections: $(grep -n '' "$C/$log" | head -20)"
  [ "$(grep '^======== ' "$C/$log" | tail -n 1 | grep -c -- '--resume')" -eq 1 ] || fail "$log: no --resume header"
done
grep -q "registered" "$C/logs/actor-1.log" || fail "the first run's actor log was lost"
# Resuming the complete run: nothing to train, eval/v<final>/ kept as it is.
before=$(stat -c '%Y %i' "$C/eval/v$final/summary.json")
launch complete 120 --total-env-steps 40000 "${SHORT[@]}" --port-base "$PC" --resume --run-dir "$C"
((rc == 0)) || fail "resuming the complete run: exit code $rc"
has complete "the run was complete already (checkpoint version $final"
has complete "checkpoint version $final was evaluated before"
[ "$(stat -c '%Y %i' "$C/eval/v$final/summary.json")" = "$before" ] || fail "eval/v$final/ was rewritten"
[ "$(grep -c '^======== ' "$C/logs/evaluator.log")" -eq 3 ] || fail "evaluator.log: not three sections"
echo "local_run_test: all checks passed"
