#!/usr/bin/env bash
# The avdrl-evaluator binary end to end: every subcommand on checkpoints from evaluator_fixture, and
# the exit status and message of each expected failure.
#   cli_test.sh AVDRL_EVALUATOR EVALUATOR_FIXTURE
set -euo pipefail
EVAL=$1
FIX=$2
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
export AVDRL_GNUPLOT=avdrl-no-such-gnuplot  # figures as scripts; gnuplot_test covers rendering

"$FIX" --out "$T/att.pb" --heads 2 --duration-s 3
"$FIX" --out "$T/mlp.pb" --heads 0 --duration-s 3 --seed 2 --version 3
"$FIX" --out "$T/bad.pb" --heads 1 --corrupt-spec

"$EVAL" --help > /dev/null
for cmd in run explain compare trace-csv causal intervene render; do
  grep -q -- "--out" <<<"$("$EVAL" "$cmd" --help)" || fail "$cmd --help"
done

"$EVAL" run --checkpoint "$T/att.pb" --episodes 4 --seed 5 --threads 2 --quiet --trace-csv \
  --label two-head --out "$T/att" > "$T/att.txt" 2> "$T/att.log"
grep -q "two-head: 4 episodes" "$T/att.txt" || fail "summary table: $(cat "$T/att.txt")"
grep -q "TTC < 1 s ratio" "$T/att.txt" || fail "summary table metric"
for f in episodes.csv summary.json run_info.pbtxt trace.pb trace.csv index.html explain/lane_changes.csv \
         explain/head_summary.csv; do
  [ -s "$T/att/$f" ] || fail "run did not write $f"
done
[ "$(wc -l < "$T/att/episodes.csv")" -eq 5 ] || fail "episodes.csv rows"
grep -q '"episodes": 4' "$T/att/summary.json" || fail "summary.json"

"$EVAL" run --checkpoint "$T/mlp.pb" --episodes 4 --seed 5 --quiet --no-trace --out "$T/mlp" \
  > /dev/null 2>&1
[ ! -e "$T/mlp/trace.pb" ] || fail "--no-trace wrote a trace"

"$EVAL" compare "$T/mlp" "$T/att" --out "$T/cmp" > "$T/cmp.txt" 2> /dev/null
grep -q "paired differences against baseline@v3" "$T/cmp.txt" || fail "compare: $(cat "$T/cmp.txt")"
for f in fig6.gp fig6_metrics.csv paired_differences.csv compare_summary.csv index.html; do
  [ -s "$T/cmp/$f" ] || fail "compare did not write $f"
done

"$EVAL" explain --trace "$T/att" --out "$T/explain" > /dev/null 2>&1
cmp -s "$T/att/episodes.csv" "$T/explain/episodes.csv" || fail "explain's metrics differ from run's"
"$EVAL" trace-csv --trace "$T/att/trace.pb" --out "$T/t.csv"
cmp -s "$T/att/trace.csv" "$T/t.csv" || fail "trace-csv differs from run --trace-csv"

# --policy idm: the scripted IDM ego on the paper's highway (no --sim-config) gives, episode by
# episode, what avdrl-sim rollout prints for the same seed (episode k is seed S + k); the run has
# the same files as a checkpoint's and names the driver.
SIM="$(dirname "$EVAL")/avdrl-sim"
PAPER_SIM="$(dirname "$0")/../../deploy/configs/paper_sim.pbtxt"
"$EVAL" run --policy idm --episodes 3 --seed 1000 --threads 2 --quiet --out "$T/idm" > "$T/idm.txt" 2> /dev/null
grep -q "^idm: 3 episodes" "$T/idm.txt" || fail "--policy idm summary: $(cat "$T/idm.txt")"
for f in episodes.csv summary.json run_info.pbtxt trace.pb index.html; do
  [ -s "$T/idm/$f" ] || fail "--policy idm did not write $f"
done
grep -q "scripted IDM ego" "$T/idm/index.html" || fail "--policy idm report does not name the driver"
grep -q 'scripted_policy: "idm"' "$T/idm/run_info.pbtxt" || fail "run_info.pbtxt does not record the driver"
cols=$(head -1 "$T/idm/episodes.csv")
col() { echo "$cols" | tr ',' '\n' | grep -nx "$1" | cut -d: -f1; }
c_ret=$(col episode_return); c_len=$(col length); c_dist=$(col distance_m); c_crash=$(col crashed)
for k in 0 1 2; do
  row=$(sed -n "$((k + 2))p" "$T/idm/episodes.csv")
  got=$(echo "$row" | awk -F, -v r="$c_ret" -v l="$c_len" -v d="$c_dist" -v c="$c_crash" \
        '{printf "%.3f %d %d %.1f", $r, $l, $c, $d}')
  want=$("$SIM" rollout --config "$PAPER_SIM" --seed $((1000 + k)) --episodes 1 --policy idm \
         | awk 'NR == 2 {printf "%.3f %d %d %.1f", $2, $3, $4, $6}')
  [ "$got" = "$want" ] || fail "--policy idm episode $k: evaluator '$got', avdrl-sim rollout '$want'"
done
expect_error_early() {  # message, command...
  local msg=$1; shift
  set +e; out=$("$@" 2>&1); rc=$?; set -e
  [ "$rc" -ne 0 ] || fail "expected failure: $*"
  grep -qF -- "$msg" <<<"$out" || fail "expected '$msg' from: $* (got: $out)"
}
expect_error_early "no scripted policy 'mobil' (there are: idm, random)" \
  "$EVAL" run --policy mobil --episodes 1 --quiet --out "$T/x"
expect_error_early "excludes" "$EVAL" run --policy idm --checkpoint "$T/att.pb" --episodes 1 --out "$T/x"

# causal: a worked example (tests/data/icd) through the binary (the tests in causal_subcommand_test compare
# every example), and the trace form on the run above, linked from its report.
ICD="$(dirname "$0")/../data/icd"
[ -r "$ICD/w4_y_structure_corr.csv" ] || fail "missing test data $ICD/w4_y_structure_corr.csv"
"$EVAL" causal --corr "$ICD/w4_y_structure_corr.csv" --n 5000 --names X1,X2,Y,Z --alpha 0.01 \
  --out "$T/icd" > "$T/icd.txt"
tail -n +2 "$T/icd/pag.csv" | cmp -s - <(tail -n +2 "$ICD/w4_y_structure_icd_pag.csv") \
  || fail "causal --corr: pag.csv differs from the worked example"
grep -q "Y --> Z" "$T/icd.txt" || fail "causal --corr did not print the edges"
"$EVAL" causal --trace "$T/att" --out "$T/att/causal" > "$T/causal.txt" 2> /dev/null
for f in index.html causal_summary.csv causal_edges.csv; do
  [ -s "$T/att/causal/$f" ] || fail "causal --trace did not write $f"
done
grep -q "avdrl-causal:begin" "$T/att/index.html" || fail "causal --trace did not link the run's report"
grep -q "^  spatial  left_right_to_middle" "$T/causal.txt" || fail "causal --trace output: $(cat "$T/causal.txt")"

# Expected failures: exit status 1 and a message naming the problem.
expect_error() {  # expect_error PATTERN COMMAND...
  local pattern=$1
  shift
  set +e
  "$@" > /dev/null 2> "$T/err.txt"
  local rc=$?
  set -e
  [ "$rc" -eq 1 ] || fail "exit status $rc (want 1) for: $* ($(cat "$T/err.txt"))"
  grep -q -- "$pattern" "$T/err.txt" || fail "no '$pattern' in: $(cat "$T/err.txt")"
}
expect_error "missing.pb' does not exist" "$EVAL" run --checkpoint "$T/missing.pb" --out "$T/x" --quiet
# Port 1 on loopback: nothing listens there.
expect_error "DEADLINE_EXCEEDED" "$EVAL" run --checkpoint tcp://127.0.0.1:1@latest --timeout-s 0.3 \
  --out "$T/x" --quiet
expect_error "model spec does not validate" "$EVAL" run --checkpoint "$T/bad.pb" --out "$T/x" --quiet
expect_error "not a lane change" "$EVAL" explain --trace "$T/att" --out "$T/x" --lane-change 3
expect_error "share no episode seed" bash -c \
  "'$EVAL' run --checkpoint '$T/mlp.pb' --episodes 2 --seed 900 --quiet --no-trace --out '$T/far' \
     > /dev/null 2>&1 && '$EVAL' compare '$T/mlp' '$T/far' --out '$T/x'"
expect_error "give exactly one of --data X.csv or --corr R.csv" "$EVAL" causal --out "$T/x"
expect_error "--head needs --trace" "$EVAL" causal --data x.csv --head 1 --out "$T/x"
expect_error "--n" "$EVAL" causal --corr x.csv --out "$T/x" --n
expect_error "is the run folder itself" "$EVAL" causal --trace "$T/att" --out "$T/att"
"$EVAL" run --checkpoint "$T/mlp.pb" --episodes 1 --quiet --no-explain --out "$T/mlp_trace" > /dev/null 2>&1
expect_error "no attention weights" "$EVAL" causal --trace "$T/mlp_trace" --out "$T/x"
# --lane-change naming a lane change that no episode had: exit 1 with an error on the console
# naming it (the report is still written, and names it too).
expect_error "lane-change 3:40: episode 3 has no lane change" \
  "$EVAL" explain --trace "$T/att" --out "$T/lc" --lane-change 3:40
[ -s "$T/lc/index.html" ] || fail "explain --lane-change 3:40 did not write its report"
expect_error "lane-change 9:4: there is no episode 9 (the episodes are 0 to 1)" \
  "$EVAL" run --checkpoint "$T/att.pb" --episodes 2 --quiet --no-trace --out "$T/lc_run" --lane-change 9:4

# --follow --run-dir: with nobody answering on the learner's port, the run dir's checkpoint files
# go into the curve (oldest first; latest.pb is the copy of version 7); the run is not complete
# (7000 of train.total_env_steps' default), so the follower stops at its idle timeout.
mkdir -p "$T/rundir/checkpoints"
cp "$T/mlp.pb" "$T/rundir/checkpoints/ckpt-0000000003.pb"
cp "$T/att.pb" "$T/rundir/checkpoints/ckpt-0000000007.pb"
cp "$T/att.pb" "$T/rundir/checkpoints/latest.pb"
mapfile -t FREE < <("$FIX" --free-ports)
"$EVAL" run --follow "tcp://127.0.0.1:${FREE[0]}" --run-dir "$T/rundir" --timeout-s 0.3 --poll-s 0.1 \
  --idle-timeout-s 1 --episodes 1 --quiet --out "$T/rundir_curve" > /dev/null 2> "$T/rundir.err" \
  || fail "--follow --run-dir: $(cat "$T/rundir.err")"
versions=$(tail -n +2 "$T/rundir_curve/curve.csv" | cut -d, -f1 | tr '\n' ' ')
[ "$versions" = "3 7 " ] || fail "--follow --run-dir curve versions: '$versions'"
[ -s "$T/rundir_curve/v7/episodes.csv" ] || fail "--follow --run-dir did not write v7/"
expect_error_early "--run-dir" "$EVAL" run --checkpoint "$T/att.pb" --run-dir "$T/rundir" --out "$T/x"

# intervene: runs on the 2-head trace (its report gets the section), and names bad flags.
grep -q -- "--offsets-s" <<<"$("$EVAL" intervene --help)" || fail "intervene --help lacks --offsets-s"
"$EVAL" intervene --checkpoint "$T/att.pb" --trace "$T/att" --out "$T/att/intervene" --quiet \
  > "$T/intervene.txt" 2> "$T/intervene.log" || fail "intervene: $(cat "$T/intervene.log")"
[ -s "$T/att/intervene/effects.csv" ] || fail "intervene did not write effects.csv"
grep -q "avdrl-interventions:begin" "$T/att/index.html" || fail "intervene did not link the run's report"
expect_error "unknown intervention 'teleport'" \
  "$EVAL" intervene --checkpoint "$T/att.pb" --trace "$T/att" --out "$T/x" --kinds remove,teleport
expect_error "verdict-offset-s 3 is not one of --offsets-s" \
  "$EVAL" intervene --checkpoint "$T/att.pb" --trace "$T/att" --out "$T/x" --offsets-s 1,2 --verdict-offset-s 3
expect_error "attention heads" \
  "$EVAL" intervene --checkpoint "$T/mlp.pb" --trace "$T/att" --out "$T/x"

set +e
"$EVAL" run --checkpoint "$T/att.pb" > /dev/null 2>&1
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "run without --out succeeded"
echo "evaluator_cli_test: all checks passed"
