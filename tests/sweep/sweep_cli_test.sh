#!/usr/bin/env bash
# avdrl-sweep end to end with the real avdrl-train and avdrl-evaluator: a tiny grid (2
# configurations x 2 seeds, short episodes, 2,048 env steps a trial) with a median-rule rung at half
# the steps, killed with SIGKILL (the sweep and its children) in the middle, then resumed by the
# same command to the end. Checks the outputs, the pruning decisions and the errors.
#   sweep_cli_test.sh BIN_DIR
set -euo pipefail
BIN=$1
SWEEP="$BIN/avdrl-sweep"
T=$(mktemp -d)
pg=""
cleanup() { [ -z "$pg" ] || kill -KILL -- "-$pg" 2>/dev/null || true; rm -rf "$T"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# Configuration c001 weights the speed term 0.1 instead of 0.4: its training return at the rung is
# far below c000's, so the median rule (at least 3 trials at the rung) must prune both its seeds,
# while c000-s1, the second trial there, is never compared.
cat > "$T/tiny.pbtxt" <<'SW'
base_preset: "paper_baseline"
set: "train.num_envs=2"
set: "train.steps_per_env=64"
set: "ppo.minibatch_size=64"
set: "train.checkpoint_every_updates=1"
set: "sim.duration_s=8"
parameter { field: "sim.paper_reward.weight_speed" values: "0.4" values: "0.1" }
seeds: 0
seeds: 1
total_env_steps: 2048
pruning { rung_fraction: 0.5 min_trials: 3 }
objective { episodes: 2 seed: 1000 }
SW

grep -q -- "--out" <<<"$("$SWEEP" --help)" || fail "--help"
"$SWEEP" "$T/tiny.pbtxt" --out "$T/x" --plan > "$T/plan.txt"
[ "$(wc -l < "$T/plan.txt")" -eq 4 ] || fail "--plan: $(cat "$T/plan.txt")"
grep -q "^c001-s1 .*--set sim.paper_reward.weight_speed=0.1 --set train.total_env_steps=2048 --seed 1$" "$T/plan.txt" \
  || fail "--plan line: $(cat "$T/plan.txt")"

# First run, killed (with every child) once a trial has written a few updates.
out="$T/sweep"
setsid "$SWEEP" "$T/tiny.pbtxt" --out "$out" --parallel 2 > "$T/run1.log" 2>&1 &
pg=$!
for _ in $(seq 1 300); do  # up to 30 s
  rows=$(cat "$out"/trials/*/run/metrics.csv 2>/dev/null | wc -l || true)
  [ "${rows:-0}" -ge 6 ] && break
  kill -0 "$pg" 2>/dev/null || break
  sleep 0.1
done
kill -KILL -- "-$pg" 2>/dev/null || fail "the sweep ended before it could be killed: $(cat "$T/run1.log")"
wait "$pg" 2>/dev/null || true
pg=""
[ ! -f "$out/results.csv" ] || fail "the killed sweep wrote results.csv"
grep -q "status: TRAINING" "$out"/trials/*/state.pbtxt || fail "no trial was training when killed"
# The trials killed with a checkpoint, and the version each must resume from.
killed=()
for f in "$out"/trials/*/state.pbtxt; do
  t=$(basename "$(dirname "$f")")
  grep -q "status: TRAINING" "$f" || continue
  [ -f "$out/trials/$t/run/checkpoints/latest.pb" ] || continue
  killed+=("$t")
done
((${#killed[@]})) || fail "no trial had a checkpoint when the sweep was killed"

# Resume: the same command finishes every trial.
"$SWEEP" "$T/tiny.pbtxt" --out "$out" --parallel 2 > "$T/run2.log" 2>&1 || fail "resume: $(cat "$T/run2.log")"
grep -q "avdrl-sweep: done" "$T/run2.log" || fail "resume did not finish: $(cat "$T/run2.log")"
# Every trial killed with a checkpoint continued from it (its run has one "resumed" line more
# than its rungs explain: a rung is a stop and a --resume too).
for t in "${killed[@]}"; do
  resumes=$(grep -c "resumed" "$out/trials/$t/run/train.log" || true)
  rungs=$(grep -c "^rung" "$out/trials/$t/state.pbtxt" || true)
  [ "$resumes" -gt "$rungs" ] || fail "$t was killed with a checkpoint but did not resume it ($resumes resumes, $rungs rungs)"
done
for f in results.csv trials.csv index.html sweep.pbtxt figures/param1.gp figures/curves.gp; do
  [ -s "$out/$f" ] || fail "no $f"
done
[ "$(wc -l < "$out/results.csv")" -eq 3 ] || fail "results.csv rows: $(cat "$out/results.csv")"
[ "$(wc -l < "$out/trials.csv")" -eq 5 ] || fail "trials.csv rows: $(cat "$out/trials.csv")"
for t in c000-s0 c000-s1 c001-s0 c001-s1; do
  st=$(sed -n 's/^status: //p' "$out/trials/$t/state.pbtxt")
  case "$st" in DONE|PRUNED) ;; *) fail "$t ended $st" ;; esac
  # Every rung decision follows the median rule, recomputed here from the earlier trials' returns
  # (plan order c000-s0, c000-s1, c001-s0, c001-s1; at least 3 values known with this one).
  r=$(sed -n 's/^ *train_return: //p' "$out/trials/$t/state.pbtxt")
  earlier=()
  for e in c000-s0 c000-s1 c001-s0 c001-s1; do
    [ "$e" = "$t" ] && break
    x=$(sed -n 's/^ *train_return: //p' "$out/trials/$e/state.pbtxt")
    [ -n "$x" ] && earlier+=("$x")
  done
  want=$(printf '%s\n' "${earlier[@]}" | sort -g | awk -v r="$r" -v n="${#earlier[@]}" '
    { v[NR] = $1 } END {
      if (n + 1 < 3 || n == 0) { print "DONE"; exit }
      m = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
      print (r + 0 < m + 0) ? "PRUNED" : "DONE" }')
  [ "$st" = "$want" ] || fail "$t ended $st; the median rule on ${earlier[*]} and $r says $want"
  if [ "$st" = DONE ]; then
    [ -s "$out/trials/$t/eval/episodes.csv" ] || fail "$t has no evaluation"
    grep -q "objective:" "$out/trials/$t/state.pbtxt" || fail "$t has no objective"
    steps=$(tail -1 "$out/trials/$t/run/metrics.csv" | cut -d, -f3)
    [ "$steps" -eq 2048 ] || fail "$t trained $steps env steps, not 2048"
  fi
done
for t in c001-s0 c001-s1; do
  grep -q "status: PRUNED" "$out/trials/$t/state.pbtxt" || fail "$t (weight_speed 0.1) was not pruned"
  steps=$(tail -1 "$out/trials/$t/run/metrics.csv" | cut -d, -f3)
  [ "$steps" -eq 1024 ] || fail "pruned $t trained $steps env steps, not 1024"
done
grep -q "^1,c000,2,0,0," <<<"$(sed -n 2p "$out/results.csv")" || fail "c000 is not ranked first: $(cat "$out/results.csv")"
grep -q "c000" "$out/index.html" || fail "index.html lacks the table"

# A finished sweep run again does nothing new; --report rewrites the outputs.
"$SWEEP" "$T/tiny.pbtxt" --out "$out" > "$T/run3.log" 2>&1 || fail "rerun: $(cat "$T/run3.log")"
grep -q "training" "$T/run3.log" && fail "a finished sweep trained again: $(cat "$T/run3.log")"
rm "$out/results.csv"
"$SWEEP" "$T/tiny.pbtxt" --out "$out" --report > /dev/null || fail "--report"
[ -s "$out/results.csv" ] || fail "--report did not write results.csv"

# Ctrl-C: a running sweep stops within seconds (trials at a checkpoint, none left running) with
# exit 130; a second avdrl-sweep on the same folder meanwhile is refused.
cp "$T/tiny.pbtxt" "$T/int.pbtxt"
sed -i 's/^seeds: 1$/seeds: 1\nseeds: 2/' "$T/int.pbtxt"
"$SWEEP" "$T/int.pbtxt" --out "$T/int" --parallel 2 > "$T/int.log" 2>&1 &
sp=$!
for _ in $(seq 1 300); do
  grep -q "status: TRAINING" "$T"/int/trials/*/state.pbtxt 2>/dev/null && break
  sleep 0.1
done
set +e
msg=$("$SWEEP" "$T/int.pbtxt" --out "$T/int" 2>&1); rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "in use by another avdrl-sweep" <<<"$msg" || fail "second sweep on one folder: $rc $msg"
kill -INT "$sp"
for _ in $(seq 1 200); do kill -0 "$sp" 2>/dev/null || break; sleep 0.1; done
kill -0 "$sp" 2>/dev/null && fail "the sweep did not stop within 20 s of SIGINT"
set +e; wait "$sp"; rc=$?; set -e
[ "$rc" -eq 130 ] || fail "SIGINT exit $rc, not 130: $(cat "$T/int.log")"
grep -q "run the same command again to resume it" "$T/int.log" || fail "no resume hint: $(cat "$T/int.log")"
pgrep -f "avdrl-train.*$T/int/" > /dev/null && fail "trainers left running after SIGINT"

# Errors: another sweep in the same folder, a bad field, a bad sweep file.
sed 's/weight_speed" values: "0.4"/weight_speed" values: "0.5"/' "$T/tiny.pbtxt" > "$T/other.pbtxt"
set +e
msg=$("$SWEEP" "$T/other.pbtxt" --out "$out" 2>&1); rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "holds a different sweep" <<<"$msg" || fail "different sweep: $rc $msg"
sed 's/sim.paper_reward.weight_speed/sim.paper_reward.weight_sped/' "$T/tiny.pbtxt" > "$T/bad.pbtxt"
set +e
msg=$("$SWEEP" "$T/bad.pbtxt" --out "$T/bad" 2>&1); rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "trial c000-s0: --set 'sim.paper_reward.weight_sped=0.4': sim.paper_reward has no field 'weight_sped'" <<<"$msg" \
  || fail "bad field: $rc $msg"
[ ! -e "$T/bad" ] || fail "a bad sweep created its folder"
echo 'parameter { feld: "x" }' > "$T/garbage.pbtxt"
set +e
msg=$("$SWEEP" "$T/garbage.pbtxt" --out "$T/g" 2>&1); rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "feld" <<<"$msg" || fail "bad sweep file: $rc $msg"
echo "sweep_cli_test: all checks passed"
